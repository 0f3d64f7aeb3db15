// Safetensors files: an 8-byte little-endian header length, a JSON header naming every tensor's
// dtype, shape and byte range, then the raw data. Opened read-only and memory-mapped; every
// entry is validated (known dtype, shape matching the byte range, range inside the file) before
// anything is returned, so a truncated or corrupt file is one clear error naming the tensor.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace cow::nn {

// Float types that weights may be stored in; kOther covers the integer buffers some exporters
// add (e.g. Hugging Face's int64 position_ids), which are listed but never read as weights.
enum class DType : int32_t { kF32, kF16, kBF16, kOther };

struct StoredTensor {
  std::string name;
  DType dtype = DType::kOther;
  std::string dtype_name;  // as written in the header: "F32", "F16", "BF16", "I64", ...
  std::vector<int64_t> shape;
  std::span<const std::byte> bytes;  // inside the mapping
  int64_t elements() const;
};

class SafetensorsFile {
 public:
  // Throws cow::Error(path, ...) for a missing, truncated or malformed file.
  static SafetensorsFile open(const std::filesystem::path& path);
  SafetensorsFile(SafetensorsFile&&) noexcept;
  SafetensorsFile& operator=(SafetensorsFile&&) noexcept;
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;
  ~SafetensorsFile();

  const std::filesystem::path& path() const { return path_; }
  const std::vector<StoredTensor>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // nullptr when absent.
  const StoredTensor* find(std::string_view name) const;
  // Converts a float tensor to f32 (out.size() == elements()); throws naming the tensor otherwise.
  void readF32(const StoredTensor& tensor, std::span<float> out) const;

 private:
  SafetensorsFile() = default;
  std::filesystem::path path_;
  void* mapping_ = nullptr;
  size_t mapping_size_ = 0;
  std::vector<StoredTensor> tensors_;
  std::map<std::string, std::string> metadata_;
};

// One tensor to write: values are f32 and rounded to `dtype` (round to nearest even) on write.
struct TensorToWrite {
  std::string name;
  DType dtype = DType::kF32;
  std::vector<int64_t> shape;
  std::span<const float> values;
};

// Writes a complete file (header sorted by name, data 8-byte aligned), via a temporary file
// renamed into place.
void writeSafetensors(const std::filesystem::path& path, std::span<const TensorToWrite> tensors,
                      const std::map<std::string, std::string>& metadata = {});

float halfToFloat(uint16_t bits);
float bfloat16ToFloat(uint16_t bits);
uint16_t floatToHalf(float value);      // round to nearest even
uint16_t floatToBfloat16(float value);  // round to nearest even

}  // namespace cow::nn
