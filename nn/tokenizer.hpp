// CLIP's byte-level BPE tokenizer with the vocabulary shipped in data/clip/
// (bpe_simple_vocab_16e6.txt.gz): HTML unescape, whitespace cleanup and lower-casing as CLIP
// does, CLIP's pre-tokenizing pattern, start/end tokens 49406/49407, context 77.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace cow::nn {

class ClipTokenizer {
 public:
  static constexpr int32_t kStartToken = 49406;
  static constexpr int32_t kEndToken = 49407;
  static constexpr int32_t kContextLength = 77;

  // Throws cow::Error(path, ...) for a missing or malformed vocabulary.
  static ClipTokenizer load(const std::filesystem::path& vocab_gz);
  ClipTokenizer(ClipTokenizer&&) noexcept;
  ClipTokenizer& operator=(ClipTokenizer&&) noexcept;
  ~ClipTokenizer();

  // The BPE ids of a text, without start/end tokens.
  std::vector<int32_t> encode(std::string_view text) const;
  // [context] ids: start, the BPE ids, end, zero padding; a text too long is truncated so
  // that the end token stays last.
  std::vector<int32_t> tokenize(std::string_view text, int32_t context = kContextLength) const;
  // The text of BPE ids (start/end/padding dropped), lower-cased as encoded.
  std::string decode(std::span<const int32_t> ids) const;

 private:
  ClipTokenizer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cow::nn
