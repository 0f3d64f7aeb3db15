// Tests of the Java properties parser on hand-written inputs.
#include "scenes/java_properties.hpp"

#include <gtest/gtest.h>

#include <iterator>
#include <random>

namespace cow {
namespace {

TEST(JavaProperties, SeparatorsAndBlanks) {
  const auto p = parseJavaProperties("a=1\nb : 2\nc 3\n  d\t=\t4  \ne=\nf\n");
  EXPECT_EQ(p.at("a"), "1");
  EXPECT_EQ(p.at("b"), "2");
  EXPECT_EQ(p.at("c"), "3");
  EXPECT_EQ(p.at("d"), "4  ");  // trailing blanks belong to the value, as in Java
  EXPECT_EQ(p.at("e"), "");
  EXPECT_EQ(p.at("f"), "");
  EXPECT_EQ(p.size(), 6u);
}

TEST(JavaProperties, CommentsAndBlankLines) {
  const auto p =
      parseJavaProperties("# a comment=1\n! another:2\n\n   \n  # indented\nkey=v#not a comment\n");
  EXPECT_EQ(p.size(), 1u);
  EXPECT_EQ(p.at("key"), "v#not a comment");
}

TEST(JavaProperties, Latin1BytesBecomeUtf8) {
  // 0xE9 is e-acute in ISO-8859-1; 0xA9 the copyright sign.
  const auto p = parseJavaProperties("name=Caf\xe9 \xa9\n");
  EXPECT_EQ(p.at("name"), "Caf\xc3\xa9 \xc2\xa9");
}

TEST(JavaProperties, UnicodeEscapes) {
  const auto p = parseJavaProperties(
      "a=Caf\\u00e9\nb=10\\u20ac\nc=\\uD83D\\uDE00\nd=\\uDE00x\ne=\\u12\nf=\\u00E9\n");
  EXPECT_EQ(p.at("a"), "Caf\xc3\xa9");
  EXPECT_EQ(p.at("b"), "10\xe2\x82\xac");    // euro sign, 3 bytes
  EXPECT_EQ(p.at("c"), "\xf0\x9f\x98\x80");  // U+1F600 from a surrogate pair
  EXPECT_EQ(p.at("d"), "\xef\xbf\xbdx");     // a lone low surrogate: U+FFFD
  EXPECT_EQ(p.at("e"), "u12");               // malformed escape kept as text
  EXPECT_EQ(p.at("f"), "\xc3\xa9");          // upper-case hex digits
}

TEST(JavaProperties, ContinuationLines) {
  const auto p = parseJavaProperties(
      "list=one, \\\n     two, \\\r\n\tthree\nnext=x\nslashes=a\\\\\nafter=y\n# comment \\\nz=1\n");
  EXPECT_EQ(p.at("list"), "one, two, three");
  EXPECT_EQ(p.at("next"), "x");
  EXPECT_EQ(p.at("slashes"), "a\\");  // an even count of backslashes does not continue
  EXPECT_EQ(p.at("after"), "y");
  EXPECT_EQ(p.at("z"), "1");  // a comment never continues
}

TEST(JavaProperties, EscapedSeparatorsAndSpecialCharacters) {
  const auto p = parseJavaProperties("a\\=b=c\nkey\\ with\\ spaces=v\\tw\\nx\ncolon\\:k:v:w\n");
  EXPECT_EQ(p.at("a=b"), "c");
  EXPECT_EQ(p.at("key with spaces"), "v\tw\nx");
  EXPECT_EQ(p.at("colon:k"), "v:w");
}

TEST(JavaProperties, CrLfAndLastKeyWins) {
  const auto p = parseJavaProperties("a=1\r\nb=2\ra=3");
  EXPECT_EQ(p.at("a"), "3");
  EXPECT_EQ(p.at("b"), "2");
}

TEST(JavaProperties, EmptyInput) {
  EXPECT_TRUE(parseJavaProperties("").empty());
  EXPECT_TRUE(parseJavaProperties("\\").size() <= 1u);  // must not crash on a lone backslash
}

}  // namespace
}  // namespace cow

namespace cow {
namespace {

// Random bytes (fixed seed) never crash the parser and always give valid UTF-8.
TEST(JavaProperties, RandomBytesGiveValidUtf8) {
  std::mt19937 rng(99);
  const auto validUtf8 = [](const std::string& s) {
    for (size_t i = 0; i < s.size();) {
      const auto c = static_cast<unsigned char>(s[i]);
      const size_t n = c < 0x80         ? 1
                       : (c >> 5) == 6  ? 2
                       : (c >> 4) == 14 ? 3
                       : (c >> 3) == 30 ? 4
                                        : 0;
      if (n == 0 || i + n > s.size()) return false;
      for (size_t k = 1; k < n; ++k) {
        if ((static_cast<unsigned char>(s[i + k]) >> 6) != 2) return false;
      }
      i += n;
    }
    return true;
  };
  const std::string pieces[] = {"\\", "\\u", "\\uD800", "\\uDC00", "=",    ":",    " ",    "\n",
                                "\r", "#",   "!",       "a",       "\xe9", "\\\n", "00e9", "\xff"};
  for (int round = 0; round < 300; ++round) {
    std::string text;
    const int n = static_cast<int>(rng() % 40);
    for (int k = 0; k < n; ++k) text += pieces[rng() % std::size(pieces)];
    for (const auto& [key, value] : parseJavaProperties(text)) {
      ASSERT_TRUE(validUtf8(key)) << round;
      ASSERT_TRUE(validUtf8(value)) << round;
    }
  }
}

}  // namespace
}  // namespace cow
