#include "nn/tokenizer.hpp"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/data_dir.hpp"
#include "engine/error.hpp"
#include "nn/prompts.hpp"

namespace cow::nn {
namespace {

const ClipTokenizer& tokenizer() {
  static const ClipTokenizer t =
      ClipTokenizer::load(dataDir() / "clip/bpe_simple_vocab_16e6.txt.gz");
  return t;
}

std::vector<int32_t> withoutPadding(std::vector<int32_t> tokens) {
  while (!tokens.empty() && tokens.back() == 0) tokens.pop_back();
  return tokens;
}

TEST(Tokenizer, KnownIds) {
  EXPECT_EQ(withoutPadding(tokenizer().tokenize("a photo of a cat.")),
            (std::vector<int32_t>{49406, 320, 1125, 539, 320, 2368, 269, 49407}));
  EXPECT_EQ(tokenizer().encode("a photo of a cat."),
            (std::vector<int32_t>{320, 1125, 539, 320, 2368, 269}));
  const std::vector<int32_t> empty = tokenizer().tokenize("");
  ASSERT_EQ(empty.size(), 77u);
  EXPECT_EQ(empty[0], ClipTokenizer::kStartToken);
  EXPECT_EQ(empty[1], ClipTokenizer::kEndToken);
  EXPECT_EQ(empty[2], 0);
}

// The Python reference (tests/data/clip/make_text_image_fixtures.py) on ~120 strings.
TEST(Tokenizer, MatchesReference) {
  std::ifstream in(std::filesystem::path(COW_CLIP_FIXTURES) / "tokens-reference.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json cases = nlohmann::json::parse(in);
  ASSERT_GE(cases.size(), 40u);
  for (const auto& c : cases) {
    const std::string text = c.at("text").get<std::string>();
    const std::vector<int32_t> expected = c.at("tokens").get<std::vector<int32_t>>();
    EXPECT_EQ(tokenizer().tokenize(text), expected) << "text: " << text;
  }
}

TEST(Tokenizer, TruncatesKeepingTheEndToken) {
  std::string text;
  for (int i = 0; i < 100; ++i) text += "cat ";
  const std::vector<int32_t> tokens = tokenizer().tokenize(text);
  ASSERT_EQ(tokens.size(), 77u);
  EXPECT_EQ(tokens.front(), ClipTokenizer::kStartToken);
  EXPECT_EQ(tokens.back(), ClipTokenizer::kEndToken);
  EXPECT_EQ(tokens[75], 2368);  // "cat</w>"

  const std::vector<int32_t> short_context = tokenizer().tokenize("a photo of a cat.", 5);
  EXPECT_EQ(short_context, (std::vector<int32_t>{49406, 320, 1125, 539, 49407}));
  // Exactly full: no truncation.
  EXPECT_EQ(tokenizer().tokenize("a photo of a cat.", 8),
            (std::vector<int32_t>{49406, 320, 1125, 539, 320, 2368, 269, 49407}));
}

TEST(Tokenizer, DecodeRoundTrip) {
  for (const char* text : {"a photo of a cat", "a blue stuffed cow", "x", "chest of drawers",
                           "unbelievably antidisestablishmentarianism", "tv monitor 2 3"}) {
    EXPECT_EQ(tokenizer().decode(tokenizer().encode(text)), text);
    EXPECT_EQ(tokenizer().decode(tokenizer().tokenize(text)), text);
  }
  // Punctuation is a word of its own; text is cleaned and lower-cased.
  EXPECT_EQ(tokenizer().decode(tokenizer().encode("Hello, World!")), "hello , world !");
  EXPECT_EQ(tokenizer().decode(tokenizer().encode("  Caf\u00e9   CR\u00c8ME ")),
            "caf\u00e9 cr\u00e8me");
  EXPECT_EQ(tokenizer().decode(std::vector<int32_t>{}), "");
  EXPECT_EQ(tokenizer().decode(std::vector<int32_t>{0, 256}), "!!");  // id 0 is "!", not padding
}

TEST(Tokenizer, CleansTextAsClip) {
  EXPECT_EQ(tokenizer().encode("Tom &amp; Jerry"), tokenizer().encode("tom & jerry"));
  EXPECT_EQ(tokenizer().encode("&amp;lt;"), tokenizer().encode("<"));  // unescaped twice
  EXPECT_EQ(tokenizer().encode("  A\t\n  CAT  "), tokenizer().encode("a cat"));
  EXPECT_EQ(tokenizer().encode("&#233;t&#xE9;"), tokenizer().encode("\u00e9t\u00e9"));
  // Invalid UTF-8 is replaced rather than rejected.
  EXPECT_FALSE(tokenizer().encode("bad \xff\xfe bytes").empty());
}

TEST(Tokenizer, FastOnAllPromptEnsembles) {
  const std::vector<std::string>& templates = promptTemplates(PromptSet::kOpenAi);
  const char* categories[] = {"chair",   "table",      "picture",       "cabinet",
                              "cushion", "sofa",       "bed",           "chest of drawers",
                              "plant",   "sink",       "toilet",        "stool",
                              "towel",   "tv monitor", "shower",        "bathtub",
                              "counter", "fireplace",  "gym equipment", "seating",
                              "clothes"};
  const ClipTokenizer fresh = ClipTokenizer::load(dataDir() / "clip/bpe_simple_vocab_16e6.txt.gz");
  const auto start = std::chrono::steady_clock::now();
  size_t total = 0;
  for (const char* category : categories) {
    for (const std::string& t : templates)
      total += fresh.tokenize(fillTemplate(t, category)).size();
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(total, 80u * 21u * 77u);
  EXPECT_LT(ms, 100.0);
  RecordProperty("milliseconds", std::to_string(ms));
}

class TokenizerFiles : public ::testing::Test {
 protected:
  std::filesystem::path dir_ =
      std::filesystem::temp_directory_path() / ("cow_tokenizer_test_" + std::to_string(::getpid()));
  void SetUp() override { std::filesystem::create_directories(dir_); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path writeGz(const std::string& name, const std::string& content) {
    const std::filesystem::path path = dir_ / name;
    gzFile f = gzopen(path.c_str(), "wb");
    gzwrite(f, content.data(), static_cast<unsigned>(content.size()));
    gzclose(f);
    return path;
  }

  static void expectErrorNaming(const std::filesystem::path& path) {
    try {
      ClipTokenizer::load(path);
      FAIL() << "no error for " << path;
    } catch (const Error& e) {
      EXPECT_EQ(e.where(), path.string());
    }
  }
};

TEST_F(TokenizerFiles, MissingFile) { expectErrorNaming(dir_ / "absent.txt.gz"); }

TEST_F(TokenizerFiles, TooFewMerges) {
  expectErrorNaming(writeGz("short.txt.gz", "#version: 0.2\ni n\nt h\n"));
}

TEST_F(TokenizerFiles, MalformedLine) {
  expectErrorNaming(writeGz("bad.txt.gz", "#version: 0.2\ni n\nthree symbols here\n"));
}

TEST_F(TokenizerFiles, NotGzip) {
  const std::filesystem::path path = dir_ / "plain.txt.gz";
  std::ofstream(path) << "#version: 0.2\ni n\n";
  expectErrorNaming(path);  // read as plain text by zlib, then too few merges
}

}  // namespace
}  // namespace cow::nn
