#include "scenes/model_cache.hpp"

#include <atomic>
#include <cstring>
#include <fstream>
#include <type_traits>

#include "engine/log.hpp"
#include "engine/shared_files.hpp"

namespace cow {
namespace {

// File layout, little-endian as written by this machine (the cache is local):
//   Header, then the payload: item id, positions [n_vertices], uvs [n_vertices],
//   triangles [n_triangles], triangle_material [n_triangles], triangle_group [n_triangles],
//   group names [n_groups], materials [n_materials], textures [n_textures].
// Strings are a uint32 length and bytes. The checksum covers the payload.
constexpr char kMagic[8] = {'C', 'O', 'W', 'M', 'O', 'D', 'E', 'L'};
constexpr uint32_t kFormatVersion = 1;

struct Header {
  char magic[8];
  uint32_t format_version;
  uint32_t converter_version;
  uint64_t payload_bytes;
  uint64_t checksum;
  uint32_t n_vertices, n_triangles, n_materials, n_groups, n_textures, reserved;
};
static_assert(sizeof(Header) == 56);

// FNV-1a over 8-byte words: fast enough to check tens of megabytes per second many times over.
uint64_t checksum(const char* data, size_t size) {
  uint64_t h = 1469598103934665603ull;
  size_t i = 0;
  for (; i + 8 <= size; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * 1099511628211ull;
  }
  for (; i < size; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * 1099511628211ull;
  return h;
}

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <typename T>
  void array(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void string(const std::string& s) {
    pod(static_cast<uint32_t>(s.size()));
    bytes_.append(s);
  }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

// Reads the payload back; every read is bounds-checked so a damaged file fails, not crashes.
class Reader {
 public:
  Reader(const char* data, size_t size) : p_(data), end_(data + size) {}
  template <typename T>
  bool pod(T& v) {
    if (static_cast<size_t>(end_ - p_) < sizeof(T)) return false;
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return true;
  }
  template <typename T>
  bool array(std::vector<T>& v, size_t count) {
    if (static_cast<size_t>(end_ - p_) / sizeof(T) < count) return false;
    v.resize(count);
    std::memcpy(v.data(), p_, count * sizeof(T));
    p_ += count * sizeof(T);
    return true;
  }
  bool string(std::string& s) {
    uint32_t n = 0;
    if (!pod(n) || static_cast<size_t>(end_ - p_) < n) return false;
    s.assign(p_, n);
    p_ += n;
    return true;
  }
  bool atEnd() const { return p_ == end_; }

 private:
  const char* p_;
  const char* end_;
};

bool parsePayload(Reader& in, const Header& h, Model& m) {
  if (!in.string(m.item_id) || !in.array(m.positions, h.n_vertices) ||
      !in.array(m.uvs, h.n_vertices) || !in.array(m.triangles, h.n_triangles) ||
      !in.array(m.triangle_material, h.n_triangles) || !in.array(m.triangle_group, h.n_triangles)) {
    return false;
  }
  m.group_names.resize(h.n_groups);
  for (std::string& name : m.group_names) {
    if (!in.string(name)) return false;
  }
  m.materials.resize(h.n_materials);
  for (Material& mat : m.materials) {
    if (!in.string(mat.name) || !in.pod(mat.diffuse) || !in.pod(mat.texture) ||
        !in.pod(mat.opacity)) {
      return false;
    }
    if (mat.texture < -1 || mat.texture >= static_cast<int32_t>(h.n_textures)) return false;
  }
  m.textures.resize(h.n_textures);
  for (Texture& t : m.textures) {
    if (!in.string(t.name) || !in.pod(t.width) || !in.pod(t.height)) return false;
    if (t.width <= 0 || t.height <= 0 || t.width > 65536 || t.height > 65536) return false;
    if (!in.array(t.rgb, static_cast<size_t>(t.width) * t.height * 3)) return false;
  }
  if (!in.atEnd()) return false;
  for (const auto& tri : m.triangles) {
    for (const uint32_t v : tri) {
      if (v >= h.n_vertices) return false;
    }
  }
  for (size_t i = 0; i < m.triangles.size(); ++i) {
    if (m.triangle_material[i] < 0 ||
        m.triangle_material[i] >= static_cast<int32_t>(h.n_materials) || m.triangle_group[i] < 0 ||
        m.triangle_group[i] >= static_cast<int32_t>(h.n_groups)) {
      return false;
    }
  }
  return true;
}

// One warning per process: an unwritable cache folder would otherwise warn for every model.
void warnCannotWrite(const std::filesystem::path& path) {
  static std::atomic<bool> warned{false};
  if (!warned.exchange(true)) {
    logWarning(path.string() + ": cannot write the model cache file (models are parsed each run)");
  }
}

}  // namespace

bool writeCachedModel(const std::filesystem::path& path, const Model& model) {
  Writer out;
  out.string(model.item_id);
  out.array(model.positions);
  out.array(model.uvs);
  out.array(model.triangles);
  out.array(model.triangle_material);
  out.array(model.triangle_group);
  for (const std::string& name : model.group_names) out.string(name);
  for (const Material& m : model.materials) {
    out.string(m.name);
    out.pod(m.diffuse);
    out.pod(m.texture);
    out.pod(m.opacity);
  }
  for (const Texture& t : model.textures) {
    out.string(t.name);
    out.pod(t.width);
    out.pod(t.height);
    out.array(t.rgb);
  }
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  h.format_version = kFormatVersion;
  h.converter_version = kModelConverterVersion;
  h.payload_bytes = out.bytes().size();
  h.checksum = checksum(out.bytes().data(), out.bytes().size());
  h.n_vertices = static_cast<uint32_t>(model.positions.size());
  h.n_triangles = static_cast<uint32_t>(model.triangles.size());
  h.n_materials = static_cast<uint32_t>(model.materials.size());
  h.n_groups = static_cast<uint32_t>(model.group_names.size());
  h.n_textures = static_cast<uint32_t>(model.textures.size());

  // A unique temporary name per process and call, renamed over the target: readers in other
  // processes see either no file or a whole one.
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  const std::filesystem::path temp = uniqueTempPath(path);
  {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    file.write(reinterpret_cast<const char*>(&h), sizeof(h));
    file.write(out.bytes().data(), static_cast<std::streamsize>(out.bytes().size()));
    file.close();
    if (!file) {
      std::filesystem::remove(temp, ec);
      warnCannotWrite(path);
      return false;
    }
  }
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    std::filesystem::remove(temp, ec);
    warnCannotWrite(path);
    return false;
  }
  return true;
}

std::optional<Model> readCachedModel(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return std::nullopt;
  Header h{};
  if (!file.read(reinterpret_cast<char*>(&h), sizeof(h))) return std::nullopt;
  if (std::memcmp(h.magic, kMagic, sizeof(kMagic)) != 0 || h.format_version != kFormatVersion ||
      h.converter_version != kModelConverterVersion || h.payload_bytes > (uint64_t{1} << 34)) {
    return std::nullopt;
  }
  std::string payload(static_cast<size_t>(h.payload_bytes), '\0');
  if (!file.read(payload.data(), static_cast<std::streamsize>(payload.size()))) return std::nullopt;
  if (file.peek() != std::char_traits<char>::eof()) return std::nullopt;
  if (checksum(payload.data(), payload.size()) != h.checksum) return std::nullopt;
  Reader in(payload.data(), payload.size());
  Model model;
  if (!parsePayload(in, h, model)) return std::nullopt;
  return model;
}

}  // namespace cow
