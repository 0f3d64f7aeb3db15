// Counting in the raw text of a written file (a page, an XML home), independently of any parser.
#pragma once

#include <cstddef>
#include <string>

namespace cow::testing {

// Occurrences of `what` in `text`, overlapping ones included.
inline size_t occurrences(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace cow::testing
