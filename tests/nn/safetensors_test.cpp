#include <gtest/gtest.h>

#include "nn/safetensors.hpp"

#include <gmock/gmock.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>

#include "engine/error.hpp"
#include "tests/support/test_support.hpp"

namespace cow::nn {
namespace {

namespace fs = std::filesystem;
using cow::testing::errorOf;
using ::testing::HasSubstr;

fs::path fixture(const std::string& name) { return fs::path(COW_CLIP_FIXTURES) / name; }

// A file with the given header text and `data_bytes` zero bytes after it.
void writeRaw(const fs::path& path, const std::string& header, size_t data_bytes) {
  std::ofstream out(path, std::ios::binary);
  uint8_t length[8];
  for (int i = 0; i < 8; ++i) length[i] = static_cast<uint8_t>(header.size() >> (8 * i));
  out.write(reinterpret_cast<const char*>(length), 8);
  out << header;
  out << std::string(data_bytes, '\0');
}

std::vector<float> readAll(const SafetensorsFile& file, const std::string& name) {
  const StoredTensor* t = file.find(name);
  EXPECT_NE(t, nullptr) << name;
  if (t == nullptr) return {};
  std::vector<float> out(t->elements());
  file.readF32(*t, out);
  return out;
}

TEST(SafetensorsTest, RoundTripsAllFloatTypes) {
  testing::TempDir dir;
  const fs::path path = dir.path() / "t.safetensors";
  const std::vector<float> values = {1.0f, -2.5f, 0.1f, 3.14159f, -1e-6f, 65504.0f};
  const float scalar = 7.25f;
  const std::vector<TensorToWrite> tensors = {
      {"b16", DType::kBF16, {2, 3}, values},
      {"a32", DType::kF32, {3, 2}, values},
      {"h16", DType::kF16, {6}, values},
      {"scalar", DType::kF32, {}, std::span<const float>(&scalar, 1)},
      {"empty", DType::kF16, {0, 4}, {}},
  };
  writeSafetensors(path, tensors, {{"format", "pt"}, {"note", "test"}});
  EXPECT_FALSE(fs::exists(path.string() + ".tmp-" + std::to_string(::getpid())));

  const SafetensorsFile file = SafetensorsFile::open(path);
  EXPECT_EQ(file.metadata().at("format"), "pt");
  EXPECT_EQ(file.metadata().at("note"), "test");
  ASSERT_EQ(file.tensors().size(), 5u);
  // Sorted by name.
  EXPECT_EQ(file.tensors()[0].name, "a32");
  EXPECT_EQ(file.tensors()[4].name, "scalar");

  const StoredTensor* a = file.find("a32");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->dtype, DType::kF32);
  EXPECT_EQ(a->dtype_name, "F32");
  EXPECT_EQ(a->shape, (std::vector<int64_t>{3, 2}));
  EXPECT_EQ(readAll(file, "a32"), values);

  const StoredTensor* h = file.find("h16");
  ASSERT_NE(h, nullptr);
  EXPECT_EQ(h->dtype, DType::kF16);
  EXPECT_EQ(h->bytes.size(), 12u);
  const StoredTensor* b = file.find("b16");
  ASSERT_NE(b, nullptr);
  EXPECT_EQ(b->dtype, DType::kBF16);
  EXPECT_EQ(b->dtype_name, "BF16");
  const std::vector<float> half = readAll(file, "h16");
  const std::vector<float> brain = readAll(file, "b16");
  for (size_t i = 0; i < values.size(); ++i) {
    EXPECT_EQ(half[i], halfToFloat(floatToHalf(values[i]))) << i;
    EXPECT_EQ(brain[i], bfloat16ToFloat(floatToBfloat16(values[i]))) << i;
    EXPECT_NEAR(half[i], values[i], std::abs(values[i]) * 0x1p-11f + 0x1p-24f);
    EXPECT_NEAR(brain[i], values[i], std::abs(values[i]) * 0x1p-8f);
  }
  EXPECT_EQ(readAll(file, "scalar"), std::vector<float>{7.25f});
  EXPECT_EQ(file.find("empty")->elements(), 0);
  EXPECT_EQ(file.find("missing"), nullptr);

  // The data starts 8-byte aligned: the header is padded.
  std::ifstream in(path, std::ios::binary);
  uint64_t header_size = 0;
  in.read(reinterpret_cast<char*>(&header_size), 8);
  EXPECT_EQ(header_size % 8, 0u);
  EXPECT_EQ(fs::file_size(path), 8 + header_size + 6 * 4 + 6 * 2 + 6 * 2 + 4);
}

TEST(SafetensorsTest, MovedFileKeepsItsMapping) {
  testing::TempDir dir;
  const fs::path path = dir.path() / "t.safetensors";
  const std::vector<float> values = {1, 2, 3, 4};
  writeSafetensors(path, std::vector<TensorToWrite>{{"x", DType::kF32, {4}, values}});
  SafetensorsFile moved = [&] {
    SafetensorsFile file = SafetensorsFile::open(path);
    return SafetensorsFile(std::move(file));
  }();
  SafetensorsFile other = SafetensorsFile::open(path);
  other = std::move(moved);
  EXPECT_EQ(readAll(other, "x"), values);
  EXPECT_EQ(other.path(), path);
}

TEST(SafetensorsTest, HalfConversionExactCases) {
  EXPECT_EQ(floatToHalf(1.0f), 0x3c00);
  EXPECT_EQ(floatToHalf(-2.5f), 0xc100);
  EXPECT_EQ(floatToHalf(0.0f), 0x0000);
  EXPECT_EQ(floatToHalf(-0.0f), 0x8000);
  EXPECT_EQ(floatToHalf(65504.0f), 0x7bff);
  EXPECT_EQ(floatToHalf(65519.0f), 0x7bff);  // below the tie: stays finite
  EXPECT_EQ(floatToHalf(65520.0f), 0x7c00);  // the tie rounds to even: infinity
  EXPECT_EQ(floatToHalf(1e10f), 0x7c00);
  EXPECT_EQ(floatToHalf(-1e10f), 0xfc00);
  // Subnormals: units of 2^-24.
  EXPECT_EQ(floatToHalf(0x1p-24f), 0x0001);
  EXPECT_EQ(floatToHalf(1023 * 0x1p-24f), 0x03ff);
  EXPECT_EQ(floatToHalf(0x1p-14f), 0x0400);            // smallest normal
  EXPECT_EQ(floatToHalf(1023.5f * 0x1p-24f), 0x0400);  // tie rounds up to even 0x400
  EXPECT_EQ(floatToHalf(0x1p-25f), 0x0000);            // tie between 0 and 1: even 0
  EXPECT_EQ(floatToHalf(1.5f * 0x1p-25f), 0x0001);
  EXPECT_EQ(floatToHalf(1.5f * 0x1p-24f), 0x0002);  // tie between 1 and 2: even 2
  EXPECT_EQ(floatToHalf(2.5f * 0x1p-24f), 0x0002);  // tie between 2 and 3: even 2
  EXPECT_EQ(floatToHalf(0x1p-30f), 0x0000);
  EXPECT_EQ(floatToHalf(std::numeric_limits<float>::denorm_min()), 0x0000);
  // Normal ties: 1 + 2^-11 lies halfway between 1 and 1 + 2^-10.
  EXPECT_EQ(floatToHalf(1.0f + 0x1p-11f), 0x3c00);
  EXPECT_EQ(floatToHalf(1.0f + 3 * 0x1p-11f), 0x3c02);
  EXPECT_EQ(floatToHalf(1.0f + 0x1p-11f + 0x1p-20f), 0x3c01);
  EXPECT_EQ(floatToHalf(2.0f - 0x1p-12f), 0x4000);  // the mantissa carry bumps the exponent
  EXPECT_EQ(floatToHalf(std::numeric_limits<float>::infinity()), 0x7c00);
  EXPECT_EQ(floatToHalf(-std::numeric_limits<float>::infinity()), 0xfc00);
  const uint16_t nan = floatToHalf(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(nan & 0x7c00, 0x7c00);
  EXPECT_NE(nan & 0x03ff, 0);
  EXPECT_NE(floatToHalf(std::bit_cast<float>(0x7f800001u)) & 0x03ff, 0);  // signalling NaN

  EXPECT_EQ(halfToFloat(0x3c00), 1.0f);
  EXPECT_EQ(halfToFloat(0xc100), -2.5f);
  EXPECT_EQ(halfToFloat(0x7bff), 65504.0f);
  EXPECT_EQ(halfToFloat(0x0001), 0x1p-24f);
  EXPECT_EQ(halfToFloat(0x03ff), 1023 * 0x1p-24f);
  EXPECT_EQ(halfToFloat(0x8001), -0x1p-24f);
  EXPECT_EQ(halfToFloat(0x0400), 0x1p-14f);
  EXPECT_TRUE(std::signbit(halfToFloat(0x8000)));
  EXPECT_EQ(halfToFloat(0x8000), 0.0f);
  EXPECT_EQ(halfToFloat(0x7c00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(halfToFloat(0xfc00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(halfToFloat(0x7e00)));
  EXPECT_TRUE(std::isnan(halfToFloat(0x7c01)));
}

TEST(SafetensorsTest, HalfRoundTripsEveryValue) {
  for (uint32_t bits = 0; bits < 0x10000; ++bits) {
    const auto h = static_cast<uint16_t>(bits);
    const float f = halfToFloat(h);
    if (std::isnan(f)) {
      EXPECT_TRUE(std::isnan(halfToFloat(floatToHalf(f)))) << bits;
      continue;
    }
    ASSERT_EQ(floatToHalf(f), h) << bits;
  }
}

TEST(SafetensorsTest, Bfloat16ConversionExactCases) {
  EXPECT_EQ(floatToBfloat16(1.0f), 0x3f80);
  EXPECT_EQ(floatToBfloat16(-2.5f), 0xc020);
  EXPECT_EQ(floatToBfloat16(1.0f + 0x1p-8f), 0x3f80);  // tie: even
  EXPECT_EQ(floatToBfloat16(1.0f + 3 * 0x1p-8f), 0x3f82);
  EXPECT_EQ(floatToBfloat16(1.0f + 0x1p-8f + 0x1p-20f), 0x3f81);
  EXPECT_EQ(floatToBfloat16(std::numeric_limits<float>::max()), 0x7f80);  // rounds to infinity
  EXPECT_EQ(floatToBfloat16(std::numeric_limits<float>::infinity()), 0x7f80);
  EXPECT_EQ(floatToBfloat16(-std::numeric_limits<float>::infinity()), 0xff80);
  EXPECT_EQ(floatToBfloat16(std::numeric_limits<float>::denorm_min()), 0x0000);
  EXPECT_EQ(floatToBfloat16(std::bit_cast<float>(0x00018000u)), 0x0002);  // subnormal tie
  const uint16_t nan = floatToBfloat16(std::bit_cast<float>(0x7f800001u));
  EXPECT_TRUE(std::isnan(bfloat16ToFloat(nan)));
  EXPECT_TRUE(std::isnan(bfloat16ToFloat(floatToBfloat16(-std::nanf("")))));
  EXPECT_EQ(bfloat16ToFloat(0x3f80), 1.0f);
  EXPECT_EQ(bfloat16ToFloat(0xc020), -2.5f);
  EXPECT_EQ(bfloat16ToFloat(0x0001), std::bit_cast<float>(0x00010000u));
  for (uint32_t bits = 0; bits < 0x10000; ++bits) {
    const float f = bfloat16ToFloat(static_cast<uint16_t>(bits));
    if (std::isnan(f)) continue;
    ASSERT_EQ(floatToBfloat16(f), bits) << bits;
  }
}

TEST(SafetensorsTest, ListsIntegerBuffersButDoesNotReadThem) {
  const fs::path path = fixture("tiny-hf.safetensors");
  const SafetensorsFile file = SafetensorsFile::open(path);
  EXPECT_EQ(file.metadata().at("format"), "pt");
  const StoredTensor* ids = file.find("vision_model.embeddings.position_ids");
  ASSERT_NE(ids, nullptr);
  EXPECT_EQ(ids->dtype, DType::kOther);
  EXPECT_EQ(ids->dtype_name, "I64");
  EXPECT_EQ(ids->shape, (std::vector<int64_t>{1, 17}));
  std::vector<float> out(17);
  const std::string msg = errorOf([&] { file.readF32(*ids, out); });
  EXPECT_THAT(msg, HasSubstr(path.string()));
  EXPECT_THAT(msg, HasSubstr("tensor 'vision_model.embeddings.position_ids' is I64"));
}

TEST(SafetensorsTest, TruncatedFileNamesTheTensor) {
  testing::TempDir dir;
  const fs::path path = dir.path() / "cut.safetensors";
  fs::copy_file(fixture("tiny-hf.safetensors"), path);
  const auto size = fs::file_size(path);
  fs::resize_file(path, size - 1000);
  const std::string msg = errorOf([&] { SafetensorsFile::open(path); });
  EXPECT_THAT(msg, HasSubstr(path.string() + ": "));
  // The last tensor in the data area (names sort there).
  EXPECT_THAT(msg, HasSubstr("tensor 'visual_projection.weight': data ends at byte " +
                             std::to_string(size) + " but the file has " +
                             std::to_string(size - 1000) + " bytes (truncated?)"));
}

TEST(SafetensorsTest, HeaderProblems) {
  testing::TempDir dir;
  const fs::path path = dir.path() / "bad.safetensors";

  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(dir.path() / "none.safetensors"); }),
              HasSubstr("none.safetensors: file not found"));

  std::ofstream(path, std::ios::binary) << "abc";
  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(path); }),
              HasSubstr("too short for a safetensors header (3 bytes)"));

  {
    std::ofstream out(path, std::ios::binary);
    const uint8_t length[8] = {0x00, 0x01, 0, 0, 0, 0, 0, 0};  // 256 bytes
    out.write(reinterpret_cast<const char*>(length), 8);
    out << "{}";
  }
  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(path); }),
              HasSubstr("header length 256 goes beyond the file (10 bytes; truncated?)"));

  {
    std::ofstream out(path, std::ios::binary);
    const uint8_t length[8] = {0, 0, 0, 0, 0, 0, 0, 0x10};
    out.write(reinterpret_cast<const char*>(length), 8);
    out << "{}";
  }
  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(path); }), HasSubstr("is too large"));

  writeRaw(path, "this is no json", 0);
  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(path); }), HasSubstr("not a JSON object"));
  writeRaw(path, "[1, 2]", 0);
  EXPECT_THAT(errorOf([&] { SafetensorsFile::open(path); }), HasSubstr("not a JSON object"));
}

TEST(SafetensorsTest, EntryProblemsNameTheTensor) {
  testing::TempDir dir;
  const fs::path path = dir.path() / "bad.safetensors";
  const auto check = [&](const std::string& header, size_t data, const std::string& expected) {
    writeRaw(path, header, data);
    const std::string msg = errorOf([&] { SafetensorsFile::open(path); });
    EXPECT_THAT(msg, HasSubstr(path.string() + ": "));
    EXPECT_THAT(msg, HasSubstr(expected)) << header;
  };
  check(R"({"w":{"dtype":"Q7","shape":[2],"data_offsets":[0,8]}})", 8,
        "tensor 'w': unknown dtype 'Q7'");
  check(R"({"w":{"dtype":"F32","shape":[2,-1],"data_offsets":[0,8]}})", 8,
        "tensor 'w': shape [2,-1] is not non-negative");
  check(R"({"w":{"dtype":"F32","shape":[2,1.5],"data_offsets":[0,8]}})", 8,
        "tensor 'w': shape [2,1.5] is not non-negative");
  check(R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8,
        "tensor 'w': data_offsets [0,8] hold 8 bytes but shape [3] of F32 needs 12");
  check(R"({"w":{"dtype":"F16","shape":[4],"data_offsets":[8,4]}})", 8,
        "tensor 'w': data_offsets [8,4] are not a byte range");
  check(R"({"w":{"dtype":"F32","shape":[2]}})", 8, "tensor 'w': no data_offsets");
  check(R"({"w":{"shape":[2],"data_offsets":[0,8]}})", 8, "tensor 'w': no dtype");
  check(R"({"w":{"dtype":"F32","data_offsets":[0,8]}})", 8, "tensor 'w': no shape");
  const std::string beyond = R"({"w":{"dtype":"I64","shape":[2],"data_offsets":[0,16]}})";
  check(beyond, 8,
        "tensor 'w': data ends at byte " + std::to_string(8 + beyond.size() + 16) +
            " but the file has " + std::to_string(8 + beyond.size() + 8) + " bytes (truncated?)");
  check(R"({"__metadata__":[1]})", 0, "__metadata__ is not a JSON object");
}

}  // namespace
}  // namespace cow::nn
