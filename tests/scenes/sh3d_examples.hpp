// The example homes of the Sweet Home 3D jar that setup unpacks, as tests read them: their XML,
// and elements counted in the raw text, independently of the parser.
#pragma once

#include <string>

#include "scenes/catalog.hpp"
#include "scenes/zip_archive.hpp"
#include "tests/support/text_support.hpp"

namespace cow::testing {

inline size_t elements(const std::string& xml, const std::string& tag) {
  return occurrences(xml, "<" + tag + " ") + occurrences(xml, "<" + tag + ">") +
         occurrences(xml, "<" + tag + "/>");
}

// "Studio" -> the text of com/eteks/sweethome3d/io/resources/examples/Studio.xml.
inline std::string exampleXml(const std::string& name) {
  const ZipArchive jar(defaultApplicationJar());
  return *jar.read("com/eteks/sweethome3d/io/resources/examples/" + name + ".xml");
}

// Studio with its first chair's catalogue id and model made into ones no catalogue has:
// "Chair (nowhere#stool)", and nothing else changed.
inline std::string studioWithAnUnknownChair() {
  std::string xml = exampleXml("Studio");
  const size_t at = xml.find("catalogId='eTeks#chair'");
  if (at == std::string::npos) return xml;  // the caller's count of unknown pieces fails
  xml.replace(at, 23, "catalogId='nowhere#stool'");
  xml.insert(xml.find(" model='", at) + 8, "nowhere/");
  return xml;
}

}  // namespace cow::testing
