// The one JSON parser, field reader and printer every file format goes through.
#include "json/json.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace cow {
namespace {

std::string errorOf(const auto& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(ParseJson, MalformedTextAndRepeatedKeysNameTheFile) {
  std::string m = errorOf([] { parseJson("{\"a\": [1, 2", "f.json"); });
  EXPECT_TRUE(contains(m, "f.json: malformed JSON: parse error at line 1, column 12")) << m;
  EXPECT_FALSE(contains(m, "json.exception")) << m;
  m = errorOf([] { parseJson("", "f.json"); });
  EXPECT_TRUE(contains(m, "f.json: malformed JSON: parse error")) << m;
  m = errorOf([] { parseJson("{\"a\": 1} x", "f.json"); });
  EXPECT_TRUE(contains(m, "malformed JSON")) << m;
  // Repeated keys, at the root and deep inside, where a plain reader keeps one silently.
  EXPECT_EQ(errorOf([] { parseJson("{\"a\": 1, \"a\": 2}", "f.json"); }),
            "f.json: key 'a' appears twice");
  EXPECT_EQ(errorOf([] { parseJson("{\"x\": [{\"b\": {}, \"c\": 0, \"b\": []}]}", "f.json"); }),
            "f.json: key 'b' appears twice");
  // The same key in sibling objects is fine.
  EXPECT_NO_THROW(parseJson("[{\"a\": 1}, {\"a\": 2}]", "f.json"));
}

TEST(ParseJson, BuildsTheSameDocumentAsThePlainParser) {
  const std::string text =
      R"({"b": [1, -2, 3.5, "s", null, true, {"z": [], "y": {}}], "a": {"k": 18446744073709551615}})";
  const Json ours = parseJson(text, "f.json");
  EXPECT_EQ(ours, Json::parse(text));
  EXPECT_EQ(ours.dump(), Json::parse(text).dump());  // member order kept
  EXPECT_TRUE(ours["a"]["k"].is_number_unsigned());
}

TEST(ParseJson, Float32ModeReadsEachDecimalStraightToTheNearestFloat) {
  // The one positive float whose shortest decimal, read as a double and then rounded to a
  // float, comes back one bit off (found by checking all 2^31 of them).
  const std::string decimal = "7.038531e-26";
  float exact = 0;
  std::from_chars(decimal.data(), decimal.data() + decimal.size(), exact);
  const auto twice = static_cast<float>(std::strtod(decimal.c_str(), nullptr));
  ASSERT_NE(std::bit_cast<uint32_t>(exact), std::bit_cast<uint32_t>(twice));

  const std::string text = "{\"v\": " + decimal + ", \"i\": 7}";
  const Json as_double = parseJson(text, "f.json");
  const Json as_float = parseJson(text, "f.json", JsonFloats::kFloat32);
  EXPECT_EQ(std::bit_cast<uint32_t>(as_double["v"].get<float>()), std::bit_cast<uint32_t>(twice));
  EXPECT_EQ(std::bit_cast<uint32_t>(as_float["v"].get<float>()), std::bit_cast<uint32_t>(exact));
  EXPECT_TRUE(as_float["i"].is_number_integer());  // integers stay integers
}

TEST(JsonFields, EveryErrorNamesTheFieldsPath) {
  const Json j = parseJson(R"({"name": 3, "rooms": [{"size": [1, "x"], "n": 1.5}],
      "big": 4294967296, "neg": -1, "flag": 1, "inf": 1e39, "id": 17, "obj": {}})",
                           "house.json");
  const JsonFields root(j, "", "house.json");
  const JsonFields room = root.element(j["rooms"][0], indexed("rooms", 0));
  EXPECT_EQ(errorOf([&] { root.str("name"); }), "house.json: field name: expected a string");
  EXPECT_EQ(errorOf([&] { root.str("colour"); }), "house.json: field colour: missing");
  EXPECT_EQ(errorOf([&] { room.numbers("size", 2); }),
            "house.json: field rooms[0].size: expected 2 finite numbers");
  EXPECT_EQ(errorOf([&] { room.v3("size"); }),
            "house.json: field rooms[0].size: expected 3 finite numbers");
  EXPECT_EQ(errorOf([&] { room.i32("n"); }), "house.json: field rooms[0].n: expected an integer");
  EXPECT_EQ(errorOf([&] { root.i32("big"); }), "house.json: field big: integer out of range");
  EXPECT_EQ(errorOf([&] { root.integer("id", 0, 10); }), "house.json: field id: out of range");
  EXPECT_EQ(root.integer("id", 0, 17), 17);
  EXPECT_EQ(errorOf([&] { root.u64("neg"); }),
            "house.json: field neg: expected a non-negative integer");
  EXPECT_EQ(errorOf([&] { root.boolean("flag"); }),
            "house.json: field flag: expected true or false");
  EXPECT_EQ(errorOf([&] { root.flt("inf"); }), "house.json: field inf: expected a finite number");
  EXPECT_DOUBLE_EQ(root.num("inf"), 1e39);  // finite as a double
  EXPECT_EQ(root.id("id"), "17");
  EXPECT_EQ(errorOf([&] { root.array("obj"); }), "house.json: field obj: expected an array");
  EXPECT_EQ(errorOf([&] { root.object("name"); }),
            "house.json: field name: expected an object, got number");
  EXPECT_EQ(errorOf([&] { JsonFields(j["rooms"], "", "house.json"); }),
            "house.json: field (root): expected an object, got array");
  EXPECT_EQ(errorOf([&] { room.fail("n", "too many"); }), "house.json: field rooms[0].n: too many");

  constexpr std::string_view kKnown[] = {"size", "n"};
  EXPECT_NO_THROW(room.onlyKeys(kKnown));
  EXPECT_EQ(errorOf([&] { root.onlyKeys(kKnown); }), "house.json: unknown key 'name'");
  EXPECT_EQ(errorOf([&] { room.object("size"); }),
            "house.json: field rooms[0].size: expected an object, got array");
}

TEST(JsonFields, ReadsWhatIsThere) {
  const Json j = parseJson(
      R"({"s": "a", "v": [0.5, -2, 3], "w": [1, 2], "t": ["x", "y"], "b": false, "z": null})",
      "f.json");
  const JsonFields f(j, "", "f.json");
  EXPECT_EQ(f.str("s"), "a");
  EXPECT_EQ(f.id("s"), "a");
  const Vec3f v = f.v3("v");
  EXPECT_EQ(v.x, 0.5f);
  EXPECT_EQ(v.y, -2.0f);
  EXPECT_EQ(v.z, 3.0f);
  EXPECT_EQ(f.v2("w").y, 2.0f);
  EXPECT_EQ(f.strings("t"), (std::vector<std::string>{"x", "y"}));
  EXPECT_FALSE(f.boolean("b"));
  EXPECT_TRUE(f.isNull("z"));
  EXPECT_FALSE(f.isNull("s"));
  EXPECT_FALSE(f.isNull("absent"));
  EXPECT_TRUE(f.has("z"));
}

TEST(PrettyJson, ShortValuesStayOnOneLineAndTheTextParsesBack) {
  const Json j = Json::parse(
      R"({"point": [1, 2], "items": [{"name": "a long enough name", "size": [1.5, 2.5, 3.5]},
          {"name": "b"}], "empty": []})");
  const std::string text = prettyJson(j, 60, 2);
  EXPECT_EQ(text,
            "{\n"
            "  \"point\": [1,2],\n"
            "  \"items\": [\n"
            "    {\"name\":\"a long enough name\",\"size\":[1.5,2.5,3.5]},\n"
            "    {\"name\":\"b\"}\n"
            "  ],\n"
            "  \"empty\": []\n"
            "}");
  EXPECT_EQ(parseJson(text, "f.json"), j);
  EXPECT_EQ(prettyJson(j, 1000, 2), j.dump());  // everything fits on one line
}

// RFC 3629's well-formed sequences, and the C0 controls and DEL, which no config value holds.
TEST(PlainText, AcceptsWellFormedUtf8WithoutControlCharacters) {
  for (const char* ok : {"", "abc", "caf\xC3\xA9", "\xE2\x82\xAC 5", "\xF0\x9F\x98\x80",
                         "\xED\x9F\xBF", "\xF4\x8F\xBF\xBF", "path/to weights.safetensors"})
    EXPECT_TRUE(isPlainText(ok)) << printableText(ok);
  for (const char* bad :
       {"\x1D", "a\tb", "\x7F", "\xC0\xAF", "\xC1\xBF", "\xE0\x80\xAF", "\xED\xA0\x80",
        "\xF4\x90\x80\x80", "\xF5\x80\x80\x80", "\xE2\x82", "\x80", "\xFF", "ok\xC3"})
    EXPECT_FALSE(isPlainText(bad)) << printableText(bad);
  EXPECT_EQ(printableText("caf\xC3\xA9\x1D\xFF!"), "caf\xC3\xA9\\x1D\\xFF!");
  // Each 2-byte sequence against the rule: lead C2..DF, then a continuation byte 80..BF.
  for (int a = 0; a < 256; ++a)
    for (int b = 0; b < 256; ++b) {
      const char text[2] = {static_cast<char>(a), static_cast<char>(b)};
      const bool one = [](int x) { return x >= 0x20 && x < 0x7F; }(a) &&
                       [](int x) { return x >= 0x20 && x < 0x7F; }(b);
      const bool two = a >= 0xC2 && a <= 0xDF && b >= 0x80 && b <= 0xBF;
      ASSERT_EQ(isPlainText(std::string_view(text, 2)), one || two) << a << " " << b;
    }
}

TEST(ShortestDouble, WritesTheFloatsOwnShortestDecimal) {
  EXPECT_EQ(Json(shortestDouble(0.1f)).dump(), "0.1");
  EXPECT_EQ(Json(static_cast<double>(0.1f)).dump(), "0.10000000149011612");
  EXPECT_EQ(Json(shortestDouble(0.18f)).dump(), "0.18");
  EXPECT_EQ(static_cast<float>(shortestDouble(0.18f)), 0.18f);
  EXPECT_EQ(shortestDouble(std::nanf("")), 0.0);
  EXPECT_EQ(shortestDouble(-INFINITY), 0.0);
}

}  // namespace
}  // namespace cow
