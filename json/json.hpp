// The project's JSON files (houses, episode datasets, episodes.jsonl, config.json, summaries)
// are read through one parser and one field reader, so that every file reports a bad value the
// same way: "<file>: field <path>: <what>", and written through one pretty-printer.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/error.hpp"
#include "engine/math.hpp"

namespace cow {

using Json = nlohmann::ordered_json;

// How parseJson keeps a number with a fraction or an exponent.
enum class JsonFloats {
  kDouble,   // the nearest double, as any JSON reader
  kFloat32,  // the float nearest the decimal itself, held exactly in the double: reading a
             // written float back through a double first could round twice (7.038531e-26
             // is one float that would come back one bit off)
};

// A whole file's bytes; cow::Error(path, "cannot be read") when it cannot be opened.
std::string readFileBytes(const std::filesystem::path& path);

// Parses one JSON text. Malformed JSON raises cow::Error(where, "malformed JSON: parse error at
// line L, column C: ..."); an object with a key twice raises "key 'k' appears twice" (the
// usual readers silently keep one of them).
Json parseJson(std::string_view text, const std::string& where,
               JsonFloats floats = JsonFloats::kDouble);
// parseJson of a whole file, its errors naming the file.
Json readJsonFile(const std::filesystem::path& path);

// Reads the fields of one JSON object; every error is cow::Error(where, "field <path>: <what>"),
// the path running from the file's root ("rooms[2].name"; "(root)" for the root itself).
class JsonFields {
 public:
  // Raises "expected an object, got <type>" unless `j` is one. `j` must outlive the reader.
  JsonFields(const Json& j, std::string path, std::string where);

  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  // The path of member `key` ("" gives this object's own path).
  std::string child(const std::string& key) const;
  const Json& json() const { return j_; }

  bool has(const std::string& key) const { return j_.contains(key); }
  // Whether the member is present and null.
  bool isNull(const std::string& key) const;
  const Json& at(const std::string& key) const;  // "missing" when absent
  // Raises "unknown key 'k'" for a member not in `keys`.
  void onlyKeys(std::span<const std::string_view> keys) const;

  // Member `key` as an object, and element `j` of one of this object's arrays, named `name`
  // ("episodes[3]").
  JsonFields object(const std::string& key) const;
  JsonFields element(const Json& j, const std::string& name) const;

  std::string str(const std::string& key) const;
  // A string, or an integer as its decimal (habitat-lab's ids are strings, some tools write
  // numbers).
  std::string id(const std::string& key) const;
  bool boolean(const std::string& key) const;  // "expected true or false"
  double num(const std::string& key) const;    // finite
  float flt(const std::string& key) const;     // finite, as a float
  int32_t i32(const std::string& key) const;   // "integer out of range" beyond int32
  // An integer in [lo, hi]; "out of range" outside it.
  int64_t integer(const std::string& key, int64_t lo, int64_t hi) const;
  uint64_t u64(const std::string& key) const;  // "expected a non-negative integer"
  const Json& array(const std::string& key) const;
  std::vector<double> numbers(const std::string& key, size_t n) const;  // n finite numbers
  std::vector<float> floats(const std::string& key, size_t n) const;    // n, finite as floats
  Vec2f v2(const std::string& key) const;
  Vec3f v3(const std::string& key) const;
  std::vector<std::string> strings(const std::string& key) const;

 private:
  // An integer in [lo, hi]; `out_of_range` is the message otherwise.
  int64_t inRange(const std::string& key, int64_t lo, int64_t hi, const char* out_of_range) const;
  const Json& j_;
  std::string path_;
  std::string where_;
};

// "name[i]", the path of an array element.
std::string indexed(const std::string& path, size_t i);

// Pretty-prints with one value per line, `indent` spaces a level, except that a value whose
// compact form is at most `one_line` characters (a point, a door, a list of names) stays on one
// line: readable, diffable and the same bytes on every machine.
std::string prettyJson(const Json& j, size_t one_line, int indent);

// The double whose shortest decimal is the float's own, so a file says 0.1 (not
// 0.10000000149011612) and reads back as the same float; non-finite values give 0.
double shortestDouble(float v);

// Text a JSON string can hold as given: valid UTF-8 without control characters (a command line
// or a file can hold any bytes; nlohmann's writer throws on invalid UTF-8).
bool isPlainText(std::string_view text);
// `text` for a message: each byte of an invalid sequence or control character as \xNN.
std::string printableText(std::string_view text);

}  // namespace cow
