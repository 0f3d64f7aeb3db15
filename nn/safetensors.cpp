#include "nn/safetensors.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <utility>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"

namespace cow::nn {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// The format is little-endian; reading and writing copy values as they are in memory.
static_assert(std::endian::native == std::endian::little);

// Headers of real checkpoints are well under a megabyte; anything this large is corruption.
constexpr uint64_t kMaxHeaderBytes = 100ull << 20;

struct DTypeInfo {
  const char* name;
  DType dtype;
  int64_t itemsize;
};

constexpr DTypeInfo kDTypes[] = {
    {"F32", DType::kF32, 4},    {"F16", DType::kF16, 2},       {"BF16", DType::kBF16, 2},
    {"F64", DType::kOther, 8},  {"I64", DType::kOther, 8},     {"I32", DType::kOther, 4},
    {"I16", DType::kOther, 2},  {"I8", DType::kOther, 1},      {"U64", DType::kOther, 8},
    {"U32", DType::kOther, 4},  {"U16", DType::kOther, 2},     {"U8", DType::kOther, 1},
    {"BOOL", DType::kOther, 1}, {"F8_E4M3", DType::kOther, 1}, {"F8_E5M2", DType::kOther, 1},
};

const DTypeInfo* dtypeInfo(std::string_view name) {
  for (const auto& info : kDTypes) {
    if (name == info.name) return &info;
  }
  return nullptr;
}

const char* dtypeName(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return "F32";
    case DType::kF16:
      return "F16";
    case DType::kBF16:
      return "BF16";
    case DType::kOther:
      break;
  }
  return "?";
}

int64_t itemsize(DType dtype) { return dtype == DType::kF32 ? 4 : 2; }

std::string shapeText(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

uint64_t readLe64(const std::byte* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<uint8_t>(p[i]);
  return v;
}

// A non-negative JSON integer, or -1.
int64_t jsonCount(const json& v) {
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    return u <= static_cast<uint64_t>(std::numeric_limits<int64_t>::max()) ? static_cast<int64_t>(u)
                                                                           : -1;
  }
  if (v.is_number_integer()) return std::max<int64_t>(v.get<int64_t>(), -1);
  return -1;
}

StoredTensor parseEntry(const std::string& where, const std::string& name, const json& entry,
                        const std::byte* data, uint64_t data_size, uint64_t data_start) {
  const std::string tensor = "tensor '" + name + "': ";
  if (!entry.is_object()) throw Error(where, tensor + "header entry is not an object");
  const auto dtype_it = entry.find("dtype");
  const auto shape_it = entry.find("shape");
  const auto offsets_it = entry.find("data_offsets");
  if (dtype_it == entry.end() || !dtype_it->is_string()) {
    throw Error(where, tensor + "no dtype string in the header");
  }
  StoredTensor t;
  t.name = name;
  t.dtype_name = dtype_it->get<std::string>();
  const DTypeInfo* info = dtypeInfo(t.dtype_name);
  if (info == nullptr) throw Error(where, tensor + "unknown dtype '" + t.dtype_name + "'");
  t.dtype = info->dtype;

  if (shape_it == entry.end() || !shape_it->is_array()) {
    throw Error(where, tensor + "no shape array in the header");
  }
  int64_t elements = 1;
  for (const json& d : *shape_it) {
    const int64_t n = jsonCount(d);
    if (n < 0) throw Error(where, tensor + "shape " + shape_it->dump() + " is not non-negative");
    t.shape.push_back(n);
    // Guard the byte count against overflow (a corrupt header, never a real tensor).
    if (n != 0 && elements > std::numeric_limits<int64_t>::max() / 16 / n) {
      throw Error(where, tensor + "shape " + shape_it->dump() + " is too large");
    }
    elements *= n;
  }

  if (offsets_it == entry.end() || !offsets_it->is_array() || offsets_it->size() != 2) {
    throw Error(where, tensor + "no data_offsets [begin, end] in the header");
  }
  const int64_t begin = jsonCount((*offsets_it)[0]);
  const int64_t end = jsonCount((*offsets_it)[1]);
  if (begin < 0 || end < begin) {
    throw Error(where, tensor + "data_offsets " + offsets_it->dump() + " are not a byte range");
  }
  const int64_t needed = elements * info->itemsize;
  if (end - begin != needed) {
    throw Error(where, tensor + "data_offsets " + offsets_it->dump() + " hold " +
                           std::to_string(end - begin) + " bytes but shape " + shapeText(t.shape) +
                           " of " + t.dtype_name + " needs " + std::to_string(needed));
  }
  if (static_cast<uint64_t>(end) > data_size) {
    throw Error(where, tensor + "data ends at byte " + std::to_string(data_start + end) +
                           " but the file has " + std::to_string(data_start + data_size) +
                           " bytes (truncated?)");
  }
  t.bytes = std::span<const std::byte>(data + begin, static_cast<size_t>(needed));
  return t;
}

// Closes a FILE and removes the half-written file unless released.
struct TmpFile {
  fs::path path;
  FILE* f = nullptr;
  ~TmpFile() {
    if (f != nullptr) {
      std::fclose(f);
      std::error_code ec;
      fs::remove(path, ec);
    }
  }
};

}  // namespace

int64_t StoredTensor::elements() const {
  int64_t n = 1;
  for (const int64_t d : shape) n *= d;
  return n;
}

SafetensorsFile SafetensorsFile::open(const fs::path& path) {
  const std::string where = path.string();
  SafetensorsFile file;
  file.path_ = path;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    throw Error(where, errno == ENOENT ? std::string("file not found")
                                       : std::string("cannot open: ") + std::strerror(errno));
  }
  struct stat st;
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw Error(where, "not a regular file");
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size < 8) {
    ::close(fd);
    throw Error(where,
                "file is too short for a safetensors header (" + std::to_string(size) + " bytes)");
  }
  void* mapping = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);  // the mapping stays valid without the descriptor
  if (mapping == MAP_FAILED) throw Error(where, std::string("cannot map: ") + std::strerror(errno));
  file.mapping_ = mapping;
  file.mapping_size_ = size;

  const auto* base = static_cast<const std::byte*>(mapping);
  const uint64_t header_size = readLe64(base);
  if (header_size > kMaxHeaderBytes) {
    throw Error(where, "header length " + std::to_string(header_size) +
                           " is too large (not a safetensors file?)");
  }
  if (header_size > size - 8) {
    throw Error(where, "header length " + std::to_string(header_size) + " goes beyond the file (" +
                           std::to_string(size) + " bytes; truncated?)");
  }
  if (header_size < 2) throw Error(where, "header is too short to hold a JSON object");
  const char* header = reinterpret_cast<const char*>(base + 8);
  const json root = json::parse(header, header + header_size, nullptr, false);
  if (root.is_discarded() || !root.is_object()) {
    throw Error(where, "header is not a JSON object (not a safetensors file?)");
  }

  const uint64_t data_start = 8 + header_size;
  const std::byte* data = base + data_start;
  const uint64_t data_size = size - data_start;
  for (const auto& [name, entry] : root.items()) {
    if (name == "__metadata__") {
      if (!entry.is_object()) throw Error(where, "__metadata__ is not a JSON object");
      for (const auto& [key, value] : entry.items()) {
        file.metadata_[key] = value.is_string() ? value.get<std::string>() : value.dump();
      }
      continue;
    }
    file.tensors_.push_back(parseEntry(where, name, entry, data, data_size, data_start));
  }
  // nlohmann's objects iterate in key order already; sort anyway since find() relies on it.
  std::sort(file.tensors_.begin(), file.tensors_.end(),
            [](const StoredTensor& a, const StoredTensor& b) { return a.name < b.name; });
  return file;
}

SafetensorsFile::SafetensorsFile(SafetensorsFile&& other) noexcept { *this = std::move(other); }

SafetensorsFile& SafetensorsFile::operator=(SafetensorsFile&& other) noexcept {
  if (this != &other) {
    std::swap(path_, other.path_);
    std::swap(mapping_, other.mapping_);
    std::swap(mapping_size_, other.mapping_size_);
    std::swap(tensors_, other.tensors_);
    std::swap(metadata_, other.metadata_);
  }
  return *this;
}

SafetensorsFile::~SafetensorsFile() {
  if (mapping_ != nullptr) ::munmap(mapping_, mapping_size_);
}

const StoredTensor* SafetensorsFile::find(std::string_view name) const {
  const auto it =
      std::lower_bound(tensors_.begin(), tensors_.end(), name,
                       [](const StoredTensor& t, std::string_view n) { return t.name < n; });
  return it != tensors_.end() && it->name == name ? &*it : nullptr;
}

void SafetensorsFile::readF32(const StoredTensor& tensor, std::span<float> out) const {
  COW_ASSERT(static_cast<int64_t>(out.size()) == tensor.elements());
  if (out.empty()) return;  // an empty tensor's bytes may have no address
  const std::byte* p = tensor.bytes.data();
  // memcpy per element: the data of a tensor need not be aligned inside the file.
  switch (tensor.dtype) {
    case DType::kF32:
      std::memcpy(out.data(), p, out.size() * sizeof(float));
      return;
    case DType::kF16:
    case DType::kBF16: {
      const bool half = tensor.dtype == DType::kF16;
      for (size_t i = 0; i < out.size(); ++i) {
        uint16_t bits;
        std::memcpy(&bits, p + 2 * i, 2);
        out[i] = half ? halfToFloat(bits) : bfloat16ToFloat(bits);
      }
      return;
    }
    case DType::kOther:
      break;
  }
  throw Error(path_.string(), "tensor '" + tensor.name + "' is " + tensor.dtype_name +
                                  ", not a float type (F32, F16 or BF16)");
}

void writeSafetensors(const fs::path& path, std::span<const TensorToWrite> tensors,
                      const std::map<std::string, std::string>& metadata) {
  std::vector<const TensorToWrite*> sorted;
  for (const auto& t : tensors) {
    COW_ASSERT(t.dtype != DType::kOther);
    int64_t n = 1;
    for (const int64_t d : t.shape) n *= d;
    COW_ASSERT(n == static_cast<int64_t>(t.values.size()));
    sorted.push_back(&t);
  }
  std::sort(sorted.begin(), sorted.end(),
            [](const TensorToWrite* a, const TensorToWrite* b) { return a->name < b->name; });

  json header = json::object();
  int64_t offset = 0;
  for (size_t i = 0; i < sorted.size(); ++i) {
    const TensorToWrite& t = *sorted[i];
    COW_ASSERT(t.name != "__metadata__" && (i == 0 || sorted[i - 1]->name != t.name));
    const int64_t bytes = static_cast<int64_t>(t.values.size()) * itemsize(t.dtype);
    header[t.name] = {{"dtype", dtypeName(t.dtype)},
                      {"shape", t.shape},
                      {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');  // the data starts 8-byte aligned

  const std::string where = path.string();
  TmpFile tmp;
  tmp.path = path;
  tmp.path += ".tmp-" + std::to_string(::getpid());
  tmp.f = std::fopen(tmp.path.c_str(), "wb");
  if (tmp.f == nullptr) throw Error(where, std::string("cannot write: ") + std::strerror(errno));
  bool ok = true;
  uint8_t length[8];
  for (int i = 0; i < 8; ++i) length[i] = static_cast<uint8_t>(text.size() >> (8 * i));
  ok = ok && std::fwrite(length, 1, 8, tmp.f) == 8;
  ok = ok && std::fwrite(text.data(), 1, text.size(), tmp.f) == text.size();
  // Values go out as they are in memory (little-endian), 16-bit types converted in chunks.
  std::vector<uint16_t> chunk;
  constexpr size_t kChunk = 1 << 16;
  for (const TensorToWrite* t : sorted) {
    if (t->dtype == DType::kF32) {
      const size_t n = t->values.size();
      ok = ok && std::fwrite(t->values.data(), sizeof(float), n, tmp.f) == n;
      continue;
    }
    const bool half = t->dtype == DType::kF16;
    for (size_t begin = 0; ok && begin < t->values.size(); begin += kChunk) {
      const size_t count = std::min(kChunk, t->values.size() - begin);
      chunk.resize(count);
      for (size_t i = 0; i < count; ++i) {
        const float v = t->values[begin + i];
        chunk[i] = half ? floatToHalf(v) : floatToBfloat16(v);
      }
      ok = std::fwrite(chunk.data(), sizeof(uint16_t), count, tmp.f) == count;
    }
  }
  const int close_result = std::fclose(tmp.f);
  tmp.f = nullptr;
  if (!ok || close_result != 0) {
    const std::string reason = std::strerror(errno);
    std::error_code ec;
    fs::remove(tmp.path, ec);
    throw Error(where, "cannot write: " + reason);
  }
  std::error_code ec;
  fs::rename(tmp.path, path, ec);
  if (ec) {
    fs::remove(tmp.path, ec);
    throw Error(where, "cannot rename the temporary file into place: " + ec.message());
  }
}

float halfToFloat(uint16_t bits) {
  const uint32_t sign = static_cast<uint32_t>(bits & 0x8000) << 16;
  const uint32_t exponent = (bits >> 10) & 0x1f;
  const uint32_t mantissa = bits & 0x3ff;
  if (exponent == 0) {
    // Zero or subnormal: mantissa * 2^-24, exact in f32.
    const float magnitude = static_cast<float>(mantissa) * 0x1p-24f;
    return std::bit_cast<float>(sign | std::bit_cast<uint32_t>(magnitude));
  }
  if (exponent == 31) return std::bit_cast<float>(sign | 0x7f800000u | (mantissa << 13));
  return std::bit_cast<float>(sign | ((exponent + 112) << 23) | (mantissa << 13));
}

uint16_t floatToHalf(float value) {
  const uint32_t bits = std::bit_cast<uint32_t>(value);
  const uint16_t sign = static_cast<uint16_t>((bits >> 16) & 0x8000);
  const uint32_t abs = bits & 0x7fffffff;
  if (abs > 0x7f800000) {  // NaN stays NaN (quiet), keeping the top payload bits
    return static_cast<uint16_t>(sign | 0x7e00 | ((abs >> 13) & 0x3ff));
  }
  // 65520 and above round to infinity (65504 is the largest half; the tie goes to even).
  if (abs >= 0x477ff000) return static_cast<uint16_t>(sign | 0x7c00);
  if (abs < 0x38800000) {
    // Below the smallest normal half (2^-14): a subnormal in units of 2^-24.
    const uint32_t exponent = abs >> 23;
    const int shift = 126 - static_cast<int>(exponent);
    if (shift > 24) return sign;  // below 2^-25 (or exactly it: the tie goes to zero)
    const uint32_t mantissa = (abs & 0x7fffff) | 0x800000;
    uint32_t q = mantissa >> shift;
    const uint32_t rest = mantissa & ((1u << shift) - 1);
    const uint32_t half = 1u << (shift - 1);
    if (rest > half || (rest == half && (q & 1))) ++q;
    return static_cast<uint16_t>(sign | q);  // q == 0x400 is the smallest normal, correctly
  }
  uint32_t h = (abs >> 13) - (112u << 10);
  const uint32_t rest = abs & 0x1fff;
  if (rest > 0x1000 || (rest == 0x1000 && (h & 1))) ++h;  // a carry bumps the exponent
  return static_cast<uint16_t>(sign | h);
}

float bfloat16ToFloat(uint16_t bits) {
  return std::bit_cast<float>(static_cast<uint32_t>(bits) << 16);
}

uint16_t floatToBfloat16(float value) {
  const uint32_t bits = std::bit_cast<uint32_t>(value);
  if ((bits & 0x7fffffff) > 0x7f800000) return static_cast<uint16_t>((bits >> 16) | 0x0040);
  return static_cast<uint16_t>((bits + 0x7fff + ((bits >> 16) & 1)) >> 16);
}

}  // namespace cow::nn
