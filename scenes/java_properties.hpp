// Java .properties files as Sweet Home 3D writes them: ISO-8859-1 bytes with \uXXXX escapes,
// decoded here to UTF-8 keys and values.
#pragma once

#include <string>
#include <string_view>
#include <unordered_map>

namespace cow {

using JavaProperties = std::unordered_map<std::string, std::string>;

// Follows java.util.Properties.load: '#'/'!' comment lines, '\' line continuations (leading
// blanks of the next line dropped), key ends at the first unescaped '=', ':' or blank, escapes
// \t \n \r \f \uXXXX (UTF-16, surrogate pairs joined) and \x for any other x. A later key
// replaces an earlier one. Never throws: a malformed \u escape keeps its characters as text.
JavaProperties parseJavaProperties(std::string_view latin1_bytes);

}  // namespace cow
