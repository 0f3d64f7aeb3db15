#include "scenes/obj_model.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <filesystem>
#include <unordered_map>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "image/image.hpp"

namespace cow {
namespace {

constexpr int kMaxTextureSize = 512;

// Sweet Home 3D's built-in material library, used by the default catalog's OBJs (they name
// materials without a mtllib). Linear diffuse colours chosen to look like the names.
struct BuiltinColour {
  const char* name;
  Vec3f kd;
};
constexpr BuiltinColour kBuiltinColours[] = {
    {"white", {0.95f, 0.95f, 0.95f}},         {"white.001", {0.95f, 0.95f, 0.95f}},
    {"flwhite", {0.90f, 0.90f, 0.88f}},       {"flwhite1", {0.90f, 0.90f, 0.88f}},
    {"archwhite", {0.93f, 0.91f, 0.85f}},     {"archwhite2", {0.90f, 0.88f, 0.82f}},
    {"offwhite.warm", {0.94f, 0.90f, 0.82f}}, {"bone", {0.89f, 0.85f, 0.79f}},
    {"bone2", {0.85f, 0.80f, 0.70f}},         {"teeth", {0.95f, 0.95f, 0.90f}},
    {"flblonde", {0.87f, 0.72f, 0.47f}},      {"flyellow", {0.90f, 0.80f, 0.30f}},
    {"yellow", {0.95f, 0.85f, 0.10f}},        {"yellowbrt", {1.00f, 0.90f, 0.20f}},
    {"yellow_green", {0.60f, 0.75f, 0.20f}},  {"amber", {0.85f, 0.55f, 0.15f}},
    {"florange", {0.95f, 0.55f, 0.15f}},      {"jetflame", {1.00f, 0.60f, 0.20f}},
    {"silver", {0.75f, 0.75f, 0.77f}},        {"ship2", {0.60f, 0.60f, 0.65f}},
    {"ltgrey", {0.75f, 0.75f, 0.75f}},        {"flltgrey", {0.70f, 0.70f, 0.70f}},
    {"grey", {0.50f, 0.50f, 0.50f}},          {"flgrey", {0.50f, 0.50f, 0.50f}},
    {"fldkgrey", {0.30f, 0.30f, 0.30f}},      {"dkgrey", {0.25f, 0.25f, 0.25f}},
    {"fldkdkgrey", {0.15f, 0.15f, 0.15f}},    {"dkdkgrey", {0.12f, 0.12f, 0.12f}},
    {"black", {0.05f, 0.05f, 0.05f}},         {"flblack", {0.08f, 0.08f, 0.08f}},
    {"tan", {0.82f, 0.71f, 0.55f}},           {"fltan", {0.80f, 0.70f, 0.55f}},
    {"lighttan", {0.87f, 0.80f, 0.65f}},      {"lighttan2", {0.87f, 0.80f, 0.65f}},
    {"lighttannew", {0.87f, 0.80f, 0.65f}},   {"sand_stone", {0.80f, 0.72f, 0.55f}},
    {"flbrown", {0.45f, 0.30f, 0.18f}},       {"brown", {0.40f, 0.26f, 0.13f}},
    {"flltbrown", {0.62f, 0.45f, 0.30f}},     {"redwood", {0.55f, 0.25f, 0.15f}},
    {"red", {0.80f, 0.10f, 0.10f}},           {"dkred", {0.50f, 0.05f, 0.05f}},
    {"ruby", {0.60f, 0.05f, 0.15f}},          {"brownlips", {0.55f, 0.30f, 0.25f}},
    {"flesh", {0.95f, 0.76f, 0.65f}},         {"brzskin", {0.70f, 0.50f, 0.35f}},
    {"dkblue", {0.10f, 0.15f, 0.45f}},        {"iris", {0.35f, 0.35f, 0.75f}},
    {"bluteal", {0.20f, 0.50f, 0.55f}},       {"bluegrey", {0.45f, 0.50f, 0.60f}},
    {"sky_blue", {0.53f, 0.81f, 0.92f}},      {"lavendar", {0.70f, 0.60f, 0.85f}},
    {"Mirror", {0.80f, 0.85f, 0.88f}},
};

// A stable colour for a material name the table lacks: the same name always looks the same.
Vec3f fallbackColour(std::string_view name) {
  uint32_t h = 2166136261u;
  for (const char c : name) h = (h ^ static_cast<unsigned char>(c)) * 16777619u;
  const auto channel = [&](int shift) { return 0.35f + 0.5f * ((h >> shift) & 0xFF) / 255.0f; };
  return {channel(0), channel(8), channel(16)};
}

Vec3f builtinColour(std::string_view name) {
  for (const BuiltinColour& c : kBuiltinColours) {
    if (name == c.name) return c.kd;
  }
  return fallbackColour(name);
}

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && isSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && (isSpace(s.back()) || s.back() == '\n')) s.remove_suffix(1);
  return s;
}

// Splits `text` into lines without copying; handles \n and \r\n.
template <typename F>
void forEachLine(std::string_view text, F&& f) {
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    f(trim(text.substr(pos, end - pos)));
    pos = end + 1;
  }
}

// Reads a float at `p` (after blanks); advances `p`. False at the end of the line or on junk.
bool readFloat(const char*& p, const char* end, float& out) {
  while (p < end && isSpace(*p)) ++p;
  if (p < end && *p == '+') ++p;
  const auto [next, ec] = std::from_chars(p, end, out);
  if (ec != std::errc()) return false;
  p = next;
  return true;
}

bool readInt(const char*& p, const char* end, long& out) {
  const auto [next, ec] = std::from_chars(p, end, out);
  if (ec != std::errc()) return false;
  p = next;
  return true;
}

std::string_view keyword(std::string_view line, std::string_view& rest) {
  size_t n = 0;
  while (n < line.size() && !isSpace(line[n])) ++n;
  rest = trim(line.substr(n));
  return line.substr(0, n);
}

std::string joinPath(const std::string& folder, std::string_view name) {
  std::string path = folder.empty() ? std::string(name) : folder + "/" + std::string(name);
  std::replace(path.begin(), path.end(), '\\', '/');
  return std::filesystem::path(path).lexically_normal().generic_string();
}

std::string baseName(std::string_view path) {
  const size_t slash = path.find_last_of("/\\");
  return std::string(slash == std::string_view::npos ? path : path.substr(slash + 1));
}

struct MtlEntry {
  Material material;
  std::string texture_path;  // as written after map_Kd, options removed
};

// map_Kd may carry options (-bm 0.03 -o 0.2 0.2 0.2 -clamp on) before a file name that may
// hold spaces. Numeric options take up to their count of numbers.
std::string textureFileName(std::string_view rest) {
  while (!rest.empty() && rest.front() == '-') {
    std::string_view after;
    const std::string_view name = keyword(rest, after);
    rest = after;
    if (name == "-blendu" || name == "-blendv" || name == "-cc" || name == "-clamp" ||
        name == "-imfchan" || name == "-type") {
      keyword(rest, after);  // one word: on/off, a channel, a type
      rest = after;
      continue;
    }
    const int count = (name == "-o" || name == "-s" || name == "-t") ? 3 : name == "-mm" ? 2 : 1;
    for (int k = 0; k < count && !rest.empty(); ++k) {
      const char* p = rest.data();
      float value;
      if (!readFloat(p, rest.data() + rest.size(), value)) break;
      rest = trim(rest.substr(static_cast<size_t>(p - rest.data())));
    }
  }
  return std::string(trim(rest));
}

std::unordered_map<std::string, MtlEntry> parseMtl(std::string_view text) {
  std::unordered_map<std::string, MtlEntry> entries;
  MtlEntry* current = nullptr;
  forEachLine(text, [&](std::string_view line) {
    std::string_view rest;
    const std::string_view key = keyword(line, rest);
    if (key == "newmtl") {
      current = &entries[std::string(rest)];
      current->material.name = std::string(rest);
      return;
    }
    if (current == nullptr) return;
    const char* p = rest.data();
    const char* end = rest.data() + rest.size();
    if (key == "Kd") {
      Vec3f kd;
      if (readFloat(p, end, kd.x)) {
        if (!readFloat(p, end, kd.y) || !readFloat(p, end, kd.z)) kd.y = kd.z = kd.x;
        const auto clamp01 = [](float v) { return std::clamp(v, 0.0f, 1.0f); };
        current->material.diffuse = {clamp01(kd.x), clamp01(kd.y), clamp01(kd.z)};
      }
    } else if (key == "d") {
      float d;
      if (readFloat(p, end, d)) current->material.opacity = std::clamp(d, 0.0f, 1.0f);
    } else if (key == "Tr") {
      float tr;
      if (readFloat(p, end, tr)) current->material.opacity = std::clamp(1.0f - tr, 0.0f, 1.0f);
    } else if (key == "map_Kd") {
      current->texture_path = textureFileName(rest);
    }
  });
  return entries;
}

}  // namespace

Texture decodeTexture(const std::string& name, const std::string& bytes) {
  RgbImage image = decodeImage(bytes, kMaxTextureSize);
  if (image.empty()) return {};  // a damaged image is reported by the caller like a missing one
  return {name, image.width, image.height, std::move(image.rgb)};
}

namespace {

// Builds one Model from OBJ text; materials come from `library` (or the built-in colours).
class ObjBuilder {
 public:
  ObjBuilder(const ZipArchive& zip, const CatalogItem& item, std::string folder)
      : zip_(zip), item_(item), folder_(std::move(folder)) {
    model_.item_id = item.id;
  }

  // Two passes: some exporters reference texture coordinates before writing them (Scopia's
  // truck), so faces are resolved against the whole file's vertices.
  void parse(std::string_view text) {
    forEachLine(text, [&](std::string_view line) { parseVertex(line); });
    vertex_head_.assign(positions_.size(), -1);
    forEachLine(text, [&](std::string_view line) { parseLine(line); });
  }

  Model finish() {
    if (bad_faces_ > 0) {
      logWarning(item_.id + ": " + std::to_string(bad_faces_) +
                 " faces with out-of-range indices skipped");
    }
    if (model_.triangles.empty()) throw Error(item_.id, "model " + item_.model + " has no faces");
    return std::move(model_);
  }

 private:
  void parseVertex(std::string_view line) {
    if (line.size() < 2 || line[0] != 'v') return;
    std::string_view rest;
    const std::string_view key = keyword(line, rest);
    const char* p = rest.data();
    const char* end = rest.data() + rest.size();
    if (key == "v") {
      Vec3f v;
      if (!readFloat(p, end, v.x) || !readFloat(p, end, v.y) || !readFloat(p, end, v.z)) {
        throw Error(item_.id, "malformed vertex line in " + item_.model);
      }
      positions_.push_back(v);
    } else if (key == "vt") {
      Vec2f t;
      if (!readFloat(p, end, t.x)) t.x = 0;
      if (!readFloat(p, end, t.y)) t.y = 0;
      texcoords_.push_back(t);
    }
  }

  void parseLine(std::string_view line) {
    if (line.empty() || line[0] == '#') return;
    std::string_view rest;
    const std::string_view key = keyword(line, rest);
    const char* p = rest.data();
    const char* end = rest.data() + rest.size();
    if (key == "v") {
      ++seen_positions_;
    } else if (key == "vt") {
      ++seen_texcoords_;
    } else if (key == "f") {
      parseFace(p, end);
    } else if (key == "o" || key == "g") {
      group_ = -1;
      group_name_ = rest.empty() ? std::string("default") : std::string(rest);
    } else if (key == "usemtl") {
      material_ = -1;
      material_name_ = std::string(rest);
    } else if (key == "mtllib") {
      loadLibrary(rest);
    }
  }

  void parseFace(const char* p, const char* end) {
    corners_.clear();
    while (true) {
      while (p < end && isSpace(*p)) ++p;
      if (p >= end) break;
      long v = 0, t = 0;
      if (!readInt(p, end, v)) break;
      if (p < end && *p == '/') {
        ++p;
        if (p < end && *p != '/') readInt(p, end, t);
        if (p < end && *p == '/') {
          ++p;
          long n = 0;
          readInt(p, end, n);
        }
      }
      while (p < end && !isSpace(*p)) ++p;
      // Negative indices count back from the latest vertex written so far.
      const long nv = static_cast<long>(positions_.size());
      const long nt = static_cast<long>(texcoords_.size());
      v = v < 0 ? static_cast<long>(seen_positions_) + v : v - 1;
      t = t < 0 ? static_cast<long>(seen_texcoords_) + t : (t == 0 ? -1 : t - 1);
      if (v < 0 || v >= nv || t >= nt || (t < -1)) {
        ++bad_faces_;
        return;
      }
      corners_.push_back(vertexFor(static_cast<uint32_t>(v), static_cast<int32_t>(t)));
    }
    if (corners_.size() < 3) return;
    const int32_t material = currentMaterial();
    const int32_t group = currentGroup();
    // A fan: exact for convex polygons, which the catalog's exporters write.
    for (size_t i = 1; i + 1 < corners_.size(); ++i) {
      model_.triangles.push_back({corners_[0], corners_[i], corners_[i + 1]});
      model_.triangle_material.push_back(material);
      model_.triangle_group.push_back(group);
    }
  }

  // One output vertex per distinct (position, texcoord) pair, found through a per-position
  // chain so that shared corners stay shared.
  uint32_t vertexFor(uint32_t v, int32_t t) {
    for (int32_t k = vertex_head_[v]; k >= 0; k = vertex_next_[k]) {
      if (vertex_texcoord_[k] == t) return static_cast<uint32_t>(k);
    }
    const auto index = static_cast<int32_t>(model_.positions.size());
    model_.positions.push_back(positions_[v]);
    model_.uvs.push_back(t >= 0 ? texcoords_[t] : Vec2f{});
    vertex_texcoord_.push_back(t);
    vertex_next_.push_back(vertex_head_[v]);
    vertex_head_[v] = index;
    return static_cast<uint32_t>(index);
  }

  int32_t currentGroup() {
    if (group_ >= 0) return group_;
    if (group_name_.empty()) group_name_ = "default";
    const auto [it, added] = group_index_.try_emplace(group_name_, model_.group_names.size());
    if (added) model_.group_names.push_back(group_name_);
    group_ = static_cast<int32_t>(it->second);
    return group_;
  }

  int32_t currentMaterial() {
    if (material_ >= 0) return material_;
    const auto [it, added] = material_index_.try_emplace(material_name_, model_.materials.size());
    if (added) model_.materials.push_back(makeMaterial(material_name_));
    material_ = static_cast<int32_t>(it->second);
    return material_;
  }

  Material makeMaterial(const std::string& name) {
    const auto it = library_.find(name);
    if (it == library_.end()) {
      Material m;
      m.name = name.empty() ? "default" : name;
      if (!name.empty()) m.diffuse = builtinColour(name);
      return m;
    }
    Material m = it->second.material;
    if (!it->second.texture_path.empty()) m.texture = textureFor(it->second.texture_path);
    return m;
  }

  // Textures are looked up relative to the OBJ's folder, then by their base name there
  // (exporters often wrote absolute paths of the author's disk).
  int32_t textureFor(const std::string& written) {
    const auto known = texture_index_.find(written);
    if (known != texture_index_.end()) return known->second;
    int32_t index = -1;
    std::optional<std::string> bytes;
    std::string path = joinPath(folder_, written);
    bytes = zip_.read(path, true);
    if (!bytes) {
      path = joinPath(folder_, baseName(written));
      bytes = zip_.read(path, true);
    }
    std::string folded = path;
    std::transform(folded.begin(), folded.end(), folded.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (const auto same = decoded_index_.find(folded); bytes && same != decoded_index_.end()) {
      index = same->second;  // another spelling of a texture already decoded
    } else if (bytes) {
      Texture texture = decodeTexture(path, *bytes);
      decoded_index_.emplace(folded, -1);
      if (texture.width > 0) {
        decoded_index_[folded] = static_cast<int32_t>(model_.textures.size());
        index = static_cast<int32_t>(model_.textures.size());
        model_.textures.push_back(std::move(texture));
      } else {
        logWarning(item_.id + ": texture " + written + " cannot be decoded, using Kd");
      }
    } else {
      logWarning(item_.id + ": texture " + written + " missing, using Kd");
    }
    texture_index_.emplace(written, index);
    return index;
  }

  void loadLibrary(std::string_view names) {
    std::optional<std::string> text = zip_.read(joinPath(folder_, names));
    if (!text) {
      // Several names on one line, or a wrong one: try each word, then the folder's only .mtl.
      std::string_view rest = names;
      while (!text && !rest.empty()) {
        std::string_view after;
        const std::string_view word = keyword(rest, after);
        text = zip_.read(joinPath(folder_, word));
        rest = after;
      }
    }
    if (!text) {
      std::string only;
      int count = 0;
      const std::string prefix = folder_.empty() ? "" : folder_ + "/";
      for (const std::string& name : zip_.names()) {
        if (name.size() > 4 && name.compare(0, prefix.size(), prefix) == 0 &&
            name.find('/', prefix.size()) == std::string::npos &&
            (name.ends_with(".mtl") || name.ends_with(".MTL"))) {
          only = name;
          ++count;
        }
      }
      if (count == 1) text = zip_.read(only);
    }
    if (!text) {
      logWarning(item_.id + ": material library " + std::string(names) + " missing");
      return;
    }
    for (auto& [name, entry] : parseMtl(*text)) library_.insert_or_assign(name, std::move(entry));
  }

  const ZipArchive& zip_;
  const CatalogItem& item_;
  std::string folder_;
  Model model_;
  std::vector<Vec3f> positions_;
  std::vector<Vec2f> texcoords_;
  std::vector<int32_t> vertex_head_;      // [Size: OBJ positions], first output vertex or -1
  std::vector<int32_t> vertex_next_;      // [Size: output vertices], next with the same position
  std::vector<int32_t> vertex_texcoord_;  // [Size: output vertices], OBJ texcoord or -1
  std::vector<uint32_t> corners_;
  std::unordered_map<std::string, MtlEntry> library_;
  std::unordered_map<std::string, size_t> group_index_, material_index_;
  std::unordered_map<std::string, int32_t> texture_index_;  // by the name as written
  std::unordered_map<std::string, int32_t> decoded_index_;  // by lower-case zip path
  std::string group_name_ = "default", material_name_;
  int32_t group_ = -1, material_ = -1;
  size_t bad_faces_ = 0;
  size_t seen_positions_ = 0, seen_texcoords_ = 0;  // during the second pass
};

}  // namespace

Model loadObjModel(const ZipArchive& zip, const CatalogItem& item) {
  const std::optional<std::string> text = zip.read(item.model);
  if (!text) throw Error(item.id, "model " + item.model + " not found in " + item.catalog);
  const size_t slash = item.model.rfind('/');
  ObjBuilder builder(zip, item, slash == std::string::npos ? "" : item.model.substr(0, slash));
  builder.parse(*text);
  Model model = builder.finish();
  fitModel(model, item);
  return model;
}

void fitModel(Model& model, const CatalogItem& item) {
  const auto& m = item.model_rotation;
  Aabb box;
  for (Vec3f& p : model.positions) {
    p = {m[0] * p.x + m[1] * p.y + m[2] * p.z, m[3] * p.x + m[4] * p.y + m[5] * p.z,
         m[6] * p.x + m[7] * p.y + m[8] * p.z};
    box.extend(p);
  }
  if (box.empty()) return;
  const Vec3f size = box.size();
  const Vec3f target{item.width_cm / 100.0f, item.height_cm / 100.0f, item.depth_cm / 100.0f};
  // A flat model (a rug, a picture) keeps zero thickness on that axis rather than dividing by 0.
  const auto scale = [](float want, float have) { return have > 1e-12f ? want / have : 1.0f; };
  const Vec3f s{scale(target.x, size.x), scale(target.y, size.y), scale(target.z, size.z)};
  const Vec3f c = box.centre();
  for (Vec3f& p : model.positions) {
    p = {(p.x - c.x) * s.x, (p.y - box.lo.y) * s.y, (p.z - c.z) * s.z};
  }
}

}  // namespace cow
