#include "scenes/java_properties.hpp"

#include <cstdint>

namespace cow {
namespace {

bool isBlank(char c) { return c == ' ' || c == '\t' || c == '\f'; }

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Appends code points as UTF-8, pairing UTF-16 surrogates that arrive as separate escapes.
class Utf8Writer {
 public:
  explicit Utf8Writer(std::string& out) : out_(out) {}
  ~Utf8Writer() { flushPending(); }

  void unit(uint32_t u) {
    if (u >= 0xD800 && u <= 0xDBFF) {
      flushPending();
      high_ = u;
      return;
    }
    if (u >= 0xDC00 && u <= 0xDFFF && high_ != 0) {
      codePoint(0x10000 + ((high_ - 0xD800) << 10) + (u - 0xDC00));
      high_ = 0;
      return;
    }
    flushPending();
    codePoint(u);
  }

 private:
  // A lone surrogate cannot be encoded: write U+FFFD instead.
  void flushPending() {
    if (high_ != 0) codePoint(0xFFFD);
    high_ = 0;
  }
  void codePoint(uint32_t c) {
    if (c >= 0xD800 && c <= 0xDFFF) c = 0xFFFD;
    if (c < 0x80) {
      out_ += static_cast<char>(c);
    } else if (c < 0x800) {
      out_ += static_cast<char>(0xC0 | (c >> 6));
      out_ += static_cast<char>(0x80 | (c & 0x3F));
    } else if (c < 0x10000) {
      out_ += static_cast<char>(0xE0 | (c >> 12));
      out_ += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
      out_ += static_cast<char>(0x80 | (c & 0x3F));
    } else {
      out_ += static_cast<char>(0xF0 | (c >> 18));
      out_ += static_cast<char>(0x80 | ((c >> 12) & 0x3F));
      out_ += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
      out_ += static_cast<char>(0x80 | (c & 0x3F));
    }
  }

  std::string& out_;
  uint32_t high_ = 0;
};

// Decodes one escaped logical-line fragment (Latin-1 with backslash escapes) into UTF-8.
std::string unescape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  {
    Utf8Writer writer(out);
    for (size_t i = 0; i < s.size(); ++i) {
      const auto c = static_cast<unsigned char>(s[i]);
      if (c != '\\' || i + 1 == s.size()) {
        writer.unit(c);
        continue;
      }
      const char e = s[++i];
      switch (e) {
        case 't':
          writer.unit('\t');
          break;
        case 'n':
          writer.unit('\n');
          break;
        case 'r':
          writer.unit('\r');
          break;
        case 'f':
          writer.unit('\f');
          break;
        case 'u': {
          uint32_t value = 0;
          bool ok = i + 4 < s.size();
          for (size_t k = 1; ok && k <= 4; ++k) {
            const int h = hexValue(s[i + k]);
            ok = h >= 0;
            value = value * 16 + static_cast<uint32_t>(ok ? h : 0);
          }
          if (ok) {
            writer.unit(value);
            i += 4;
          } else {
            writer.unit('u');
          }
          break;
        }
        default:
          writer.unit(static_cast<unsigned char>(e));
          break;
      }
    }
  }
  return out;
}

}  // namespace

JavaProperties parseJavaProperties(std::string_view bytes) {
  JavaProperties properties;
  size_t pos = 0;
  std::string logical;  // one logical line, continuations joined, escapes still in place
  while (pos < bytes.size()) {
    // Start of a natural line: skip its leading blanks; blank and comment lines are dropped.
    while (pos < bytes.size() && isBlank(bytes[pos])) ++pos;
    if (pos >= bytes.size()) break;
    if (bytes[pos] == '\n' || bytes[pos] == '\r') {
      ++pos;
      continue;
    }
    if (bytes[pos] == '#' || bytes[pos] == '!') {
      while (pos < bytes.size() && bytes[pos] != '\n' && bytes[pos] != '\r') ++pos;
      continue;
    }
    logical.clear();
    for (;;) {
      const size_t begin = pos;
      while (pos < bytes.size() && bytes[pos] != '\n' && bytes[pos] != '\r') ++pos;
      std::string_view natural = bytes.substr(begin, pos - begin);
      if (pos < bytes.size()) {
        if (bytes[pos] == '\r' && pos + 1 < bytes.size() && bytes[pos + 1] == '\n') ++pos;
        ++pos;
      }
      // An odd number of trailing backslashes escapes the line terminator.
      size_t slashes = 0;
      while (slashes < natural.size() && natural[natural.size() - 1 - slashes] == '\\') ++slashes;
      if (slashes % 2 == 1) {
        logical.append(natural.substr(0, natural.size() - 1));
        while (pos < bytes.size() && isBlank(bytes[pos])) ++pos;
        if (pos < bytes.size()) continue;
        break;
      }
      logical.append(natural);
      break;
    }
    // The key ends at the first unescaped separator.
    size_t key_end = 0;
    bool escaped = false;
    for (; key_end < logical.size(); ++key_end) {
      const char c = logical[key_end];
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '=' || c == ':' || isBlank(c)) {
        break;
      }
    }
    size_t value_begin = key_end;
    while (value_begin < logical.size() && isBlank(logical[value_begin])) ++value_begin;
    if (value_begin < logical.size() &&
        (logical[value_begin] == '=' || logical[value_begin] == ':')) {
      ++value_begin;
      while (value_begin < logical.size() && isBlank(logical[value_begin])) ++value_begin;
    }
    std::string_view line(logical);
    properties[unescape(line.substr(0, key_end))] = unescape(line.substr(value_begin));
  }
  return properties;
}

}  // namespace cow
