// Safetensors files (CLIP weights): opened (memory-mapped, so the input goes through a file)
// and every float tensor read.
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <vector>

#include "fuzz/fuzz_input.hpp"
#include "nn/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  static const std::filesystem::path path =
      std::filesystem::temp_directory_path() /
      ("cow-fuzz-" + std::to_string(::getpid()) + ".safetensors");
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  fuzz::refusedCleanly([&] {
    const nn::SafetensorsFile file = nn::SafetensorsFile::open(path);
    for (const nn::StoredTensor& tensor : file.tensors()) {
      if (tensor.dtype == nn::DType::kOther) continue;
      std::vector<float> values(static_cast<size_t>(tensor.elements()));
      file.readF32(tensor, values);
    }
  });
  return 0;
}
