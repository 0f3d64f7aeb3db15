#include "json/json.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace cow {
namespace {

// Builds the document from the parser's events, checking for repeated keys as it goes and
// reading floats as JsonFloats says.
class DocumentBuilder : public nlohmann::json_sax<Json> {
 public:
  explicit DocumentBuilder(JsonFloats floats) : floats_(floats) {}

  Json root;
  std::string error;

  bool null() override { return put(Json(nullptr)); }
  bool boolean(bool v) override { return put(Json(v)); }
  bool number_integer(number_integer_t v) override { return put(Json(v)); }
  bool number_unsigned(number_unsigned_t v) override { return put(Json(v)); }
  bool number_float(number_float_t v, const string_t& token) override {
    if (floats_ == JsonFloats::kFloat32) {
      float f = 0;
      const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), f);
      // Beyond the float range from_chars refuses: the double, which is out of range too.
      if (ec == std::errc() && end == token.data() + token.size()) v = f;
    }
    return put(Json(v));
  }
  bool string(string_t& v) override { return put(Json(std::move(v))); }
  bool binary(binary_t&) override { return fail("binary values are not JSON"); }
  bool start_object(std::size_t) override { return open(Json::object()); }
  bool start_array(std::size_t) override { return open(Json::array()); }
  bool end_object() override { return close(); }
  bool end_array() override { return close(); }
  bool key(string_t& k) override {
    if (stack_.back()->contains(k)) return fail("key '" + k + "' appears twice");
    key_ = std::move(k);
    return true;
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) override {
    // nlohmann's message starts "[json.exception.parse_error.101] parse error at ..."; keep
    // the part after the tag.
    const std::string what = e.what();
    const size_t tag = what.find("] ");
    return fail("malformed JSON: " + (tag == std::string::npos ? what : what.substr(tag + 2)));
  }

 private:
  // Places a value where the parser is: the root, the next array element, or the member
  // whose key came last. Returns where it went.
  Json* place(Json&& v) {
    if (stack_.empty()) {
      root = std::move(v);
      return &root;
    }
    Json& parent = *stack_.back();
    if (parent.is_array()) {
      parent.push_back(std::move(v));
      return &parent.back();
    }
    Json& member = parent[key_];
    member = std::move(v);
    return &member;
  }
  bool put(Json&& v) {
    place(std::move(v));
    return true;
  }
  bool open(Json&& container) {
    stack_.push_back(place(std::move(container)));
    return true;
  }
  bool close() {
    stack_.pop_back();
    return true;
  }
  bool fail(std::string what) {
    if (error.empty()) error = std::move(what);
    return false;
  }

  JsonFloats floats_;
  std::vector<Json*> stack_;  // the open containers, innermost last
  std::string key_;
};

}  // namespace

std::string readFileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "cannot be read");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

Json readJsonFile(const std::filesystem::path& path) {
  return parseJson(readFileBytes(path), path.string());
}

Json parseJson(std::string_view text, const std::string& where, JsonFloats floats) {
  DocumentBuilder builder(floats);
  if (!Json::sax_parse(text, &builder))
    throw Error(where, builder.error.empty() ? "malformed JSON" : builder.error);
  return std::move(builder.root);
}

JsonFields::JsonFields(const Json& j, std::string path, std::string where)
    : j_(j), path_(std::move(path)), where_(std::move(where)) {
  if (!j_.is_object()) fail("", std::string("expected an object, got ") + j_.type_name());
}

void JsonFields::fail(const std::string& key, const std::string& what) const {
  const std::string field = child(key);
  throw Error(where_, "field " + (field.empty() ? std::string("(root)") : field) + ": " + what);
}

std::string JsonFields::child(const std::string& key) const {
  if (key.empty()) return path_;
  return path_.empty() ? key : path_ + "." + key;
}

bool JsonFields::isNull(const std::string& key) const {
  const auto it = j_.find(key);
  return it != j_.end() && it->is_null();
}

const Json& JsonFields::at(const std::string& key) const {
  const auto it = j_.find(key);
  if (it == j_.end()) fail(key, "missing");
  return *it;
}

void JsonFields::onlyKeys(std::span<const std::string_view> keys) const {
  for (const auto& [key, value] : j_.items()) {
    bool known = false;
    for (const std::string_view k : keys) known = known || k == key;
    if (!known)
      throw Error(where_,
                  (path_.empty() ? "" : "field " + path_ + ": ") + "unknown key '" + key + "'");
  }
}

JsonFields JsonFields::object(const std::string& key) const {
  return JsonFields(at(key), child(key), where_);
}

JsonFields JsonFields::element(const Json& j, const std::string& name) const {
  return JsonFields(j, child(name), where_);
}

std::string JsonFields::str(const std::string& key) const {
  const Json& v = at(key);
  if (!v.is_string()) fail(key, "expected a string");
  return v.get<std::string>();
}

std::string JsonFields::id(const std::string& key) const {
  const Json& v = at(key);
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_integer()) return std::to_string(v.get<int64_t>());
  fail(key, "expected a string or an integer");
}

bool JsonFields::boolean(const std::string& key) const {
  const Json& v = at(key);
  if (!v.is_boolean()) fail(key, "expected true or false");
  return v.get<bool>();
}

double JsonFields::num(const std::string& key) const {
  const Json& v = at(key);
  if (!v.is_number()) fail(key, "expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(key, "expected a finite number");
  return d;
}

float JsonFields::flt(const std::string& key) const {
  const float f = static_cast<float>(num(key));
  if (!std::isfinite(f)) fail(key, "expected a finite number");
  return f;
}

int32_t JsonFields::i32(const std::string& key) const {
  return static_cast<int32_t>(inRange(key, INT32_MIN, INT32_MAX, "integer out of range"));
}

int64_t JsonFields::integer(const std::string& key, int64_t lo, int64_t hi) const {
  return inRange(key, lo, hi, "out of range");
}

int64_t JsonFields::inRange(const std::string& key, int64_t lo, int64_t hi,
                            const char* out_of_range) const {
  const Json& v = at(key);
  if (!v.is_number_integer()) fail(key, "expected an integer");
  if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(hi))
    fail(key, out_of_range);
  const int64_t i = v.get<int64_t>();
  if (i < lo || i > hi) fail(key, out_of_range);
  return i;
}

uint64_t JsonFields::u64(const std::string& key) const {
  const Json& v = at(key);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<int64_t>() >= 0))
    fail(key, "expected a non-negative integer");
  return v.get<uint64_t>();
}

const Json& JsonFields::array(const std::string& key) const {
  const Json& v = at(key);
  if (!v.is_array()) fail(key, "expected an array");
  return v;
}

std::vector<double> JsonFields::numbers(const std::string& key, size_t n) const {
  const Json& v = array(key);
  const std::string what = "expected " + std::to_string(n) + " finite numbers";
  if (v.size() != n) fail(key, what);
  std::vector<double> out;
  for (const Json& x : v) {
    if (!x.is_number() || !std::isfinite(x.get<double>())) fail(key, what);
    out.push_back(x.get<double>());
  }
  return out;
}

std::vector<float> JsonFields::floats(const std::string& key, size_t n) const {
  std::vector<float> out;
  for (double x : numbers(key, n)) {
    // Finite as a double can still be beyond float's range (1e55 is inf as a float).
    if (!std::isfinite(static_cast<float>(x)))
      fail(key, "expected " + std::to_string(n) + " finite numbers");
    out.push_back(static_cast<float>(x));
  }
  return out;
}

Vec2f JsonFields::v2(const std::string& key) const {
  const auto f = floats(key, 2);
  return {f[0], f[1]};
}

Vec3f JsonFields::v3(const std::string& key) const {
  const auto f = floats(key, 3);
  return {f[0], f[1], f[2]};
}

std::vector<std::string> JsonFields::strings(const std::string& key) const {
  std::vector<std::string> out;
  for (const Json& x : array(key)) {
    if (!x.is_string()) fail(key, "expected an array of strings");
    out.push_back(x.get<std::string>());
  }
  return out;
}

std::string indexed(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

namespace {

void emit(const Json& j, size_t one_line, int indent, int depth, std::string& out) {
  const std::string compact = j.dump();
  if (!j.is_structured() || j.empty() || compact.size() <= one_line) {
    out += compact;
    return;
  }
  out += j.is_object() ? '{' : '[';
  out += '\n';
  bool first = true;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!first) out += ",\n";
    first = false;
    out.append(static_cast<size_t>(indent * (depth + 1)), ' ');
    if (j.is_object()) out += Json(it.key()).dump() + ": ";
    emit(*it, one_line, indent, depth + 1, out);
  }
  out += '\n';
  out.append(static_cast<size_t>(indent * depth), ' ');
  out += j.is_object() ? '}' : ']';
}

}  // namespace

std::string prettyJson(const Json& j, size_t one_line, int indent) {
  std::string out;
  emit(j, one_line, indent, 0, out);
  return out;
}

double shortestDouble(float v) {
  if (!std::isfinite(v)) return 0.0;
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  COW_ASSERT(ec == std::errc());
  double d = 0;
  std::from_chars(buffer, end, d);
  return d;
}

namespace {

// The length of the valid UTF-8 sequence (no control character) at text[at], 0 when invalid.
size_t plainSequence(std::string_view text, size_t at) {
  const auto byte = [&](size_t i) { return static_cast<uint8_t>(text[i]); };
  const uint8_t b = byte(at);
  if (b < 0x80) return b >= 0x20 && b != 0x7F ? 1 : 0;
  // Lead byte -> sequence length and the range of its first continuation byte (RFC 3629).
  size_t n = 0;
  uint8_t lo = 0x80, hi = 0xBF;
  if (b >= 0xC2 && b <= 0xDF) {
    n = 2;
  } else if (b >= 0xE0 && b <= 0xEF) {
    n = 3;
    if (b == 0xE0) lo = 0xA0;
    if (b == 0xED) hi = 0x9F;  // no surrogates
  } else if (b >= 0xF0 && b <= 0xF4) {
    n = 4;
    if (b == 0xF0) lo = 0x90;
    if (b == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (at + n > text.size() || byte(at + 1) < lo || byte(at + 1) > hi) return 0;
  for (size_t i = 2; i < n; ++i)
    if (byte(at + i) < 0x80 || byte(at + i) > 0xBF) return 0;
  return n;
}

}  // namespace

bool isPlainText(std::string_view text) {
  for (size_t at = 0; at < text.size();) {
    const size_t n = plainSequence(text, at);
    if (n == 0) return false;
    at += n;
  }
  return true;
}

std::string printableText(std::string_view text) {
  std::string out;
  for (size_t at = 0; at < text.size();) {
    const size_t n = plainSequence(text, at);
    if (n > 0) {
      out.append(text.substr(at, n));
      at += n;
      continue;
    }
    char hex[8];
    std::snprintf(hex, sizeof hex, "\\x%02X",
                  static_cast<unsigned>(static_cast<uint8_t>(text[at])));
    out += hex;
    ++at;
  }
  return out;
}

}  // namespace cow
