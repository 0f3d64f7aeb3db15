// The example homes of the Sweet Home 3D jar that setup unpacks, as tests read them: their XML,
// and elements counted in the raw text, independently of the parser.
#pragma once

#include <string>

#include "scenes/catalog.hpp"
#include "scenes/zip_archive.hpp"

namespace cow::testing {

inline size_t occurrences(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

inline size_t elements(const std::string& xml, const std::string& tag) {
  return occurrences(xml, "<" + tag + " ") + occurrences(xml, "<" + tag + ">") +
         occurrences(xml, "<" + tag + "/>");
}

// "Studio" -> the text of com/eteks/sweethome3d/io/resources/examples/Studio.xml.
inline std::string exampleXml(const std::string& name) {
  const ZipArchive jar(defaultApplicationJar());
  return *jar.read("com/eteks/sweethome3d/io/resources/examples/" + name + ".xml");
}

}  // namespace cow::testing
