// Writes small uncompressed ("stored") zip files for tests, so that catalog readers can be fed
// hand-made archives with known contents.
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

namespace cow::testing {

inline uint32_t crc32(const std::string& data) {
  uint32_t crc = 0xFFFFFFFFu;
  for (const char ch : data) {
    crc ^= static_cast<unsigned char>(ch);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// members: (name, bytes). Returns the offset of each member's data in the file, for tests
// that damage it.
inline std::vector<size_t> writeStoredZip(
    const std::filesystem::path& path,
    const std::vector<std::pair<std::string, std::string>>& members) {
  std::string out, central;
  std::vector<size_t> data_offsets;
  const auto u16 = [](std::string& s, uint32_t v) {
    s += static_cast<char>(v & 0xFF);
    s += static_cast<char>((v >> 8) & 0xFF);
  };
  const auto u32 = [&](std::string& s, uint32_t v) {
    u16(s, v & 0xFFFF);
    u16(s, v >> 16);
  };
  for (const auto& [name, data] : members) {
    const uint32_t offset = static_cast<uint32_t>(out.size());
    const uint32_t crc = crc32(data);
    const auto size = static_cast<uint32_t>(data.size());
    u32(out, 0x04034b50);  // local file header
    u16(out, 20);          // version needed
    u16(out, 0);           // flags
    u16(out, 0);           // method: stored
    u16(out, 0);           // time
    u16(out, 0x21);        // date: 1980-01-01
    u32(out, crc);
    u32(out, size);
    u32(out, size);
    u16(out, static_cast<uint32_t>(name.size()));
    u16(out, 0);
    out += name;
    data_offsets.push_back(out.size());
    out += data;
    u32(central, 0x02014b50);  // central directory header
    u16(central, 20);
    u16(central, 20);
    u16(central, 0);
    u16(central, 0);
    u16(central, 0);
    u16(central, 0x21);
    u32(central, crc);
    u32(central, size);
    u32(central, size);
    u16(central, static_cast<uint32_t>(name.size()));
    u16(central, 0);
    u16(central, 0);
    u16(central, 0);
    u16(central, 0);
    u32(central, 0);
    u32(central, offset);
    central += name;
  }
  const auto central_offset = static_cast<uint32_t>(out.size());
  out += central;
  u32(out, 0x06054b50);  // end of central directory
  u16(out, 0);
  u16(out, 0);
  u16(out, static_cast<uint32_t>(members.size()));
  u16(out, static_cast<uint32_t>(members.size()));
  u32(out, static_cast<uint32_t>(central.size()));
  u32(out, central_offset);
  u16(out, 0);
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file.write(out.data(), static_cast<std::streamsize>(out.size()));
  return data_offsets;
}

// An uncompressed 24-bit BMP; `rgb` is [height][width][3], row 0 at the top.
inline std::string makeBmp(int width, int height, const std::vector<uint8_t>& rgb) {
  const int row_bytes = (width * 3 + 3) / 4 * 4;
  const uint32_t pixels = static_cast<uint32_t>(row_bytes * height);
  std::string s;
  const auto u16 = [&](uint32_t v) {
    s += static_cast<char>(v & 0xFF);
    s += static_cast<char>((v >> 8) & 0xFF);
  };
  const auto u32 = [&](uint32_t v) {
    u16(v & 0xFFFF);
    u16(v >> 16);
  };
  s += "BM";
  u32(54 + pixels);
  u32(0);
  u32(54);
  u32(40);
  u32(static_cast<uint32_t>(width));
  u32(static_cast<uint32_t>(height));  // positive: rows stored bottom-up
  u16(1);
  u16(24);
  u32(0);
  u32(pixels);
  u32(2835);
  u32(2835);
  u32(0);
  u32(0);
  for (int r = height - 1; r >= 0; --r) {
    for (int c = 0; c < width; ++c) {
      const size_t i = (static_cast<size_t>(r) * width + c) * 3;
      s += static_cast<char>(rgb[i + 2]);  // BMP stores blue, green, red
      s += static_cast<char>(rgb[i + 1]);
      s += static_cast<char>(rgb[i]);
    }
    s.append(static_cast<size_t>(row_bytes - width * 3), '\0');
  }
  return s;
}

}  // namespace cow::testing
