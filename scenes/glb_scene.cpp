#include "scenes/glb_scene.hpp"

#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <unordered_map>

#include "engine/error.hpp"
#include "engine/hash.hpp"
#include "engine/log.hpp"
#include "engine/shared_files.hpp"
#include "image/image.hpp"
#include "json/json.hpp"
#include "scenes/polygon.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;
using tinygltf::Value;

// Appends `bytes` to the buffer as a view of its own (4-byte aligned); returns the view.
int addView(tinygltf::Model& model, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = model.buffers[0].data;
  while (data.size() % 4 != 0) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;  // 0: none (an image's bytes)
  const auto* p = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), p, p + size);
  model.bufferViews.push_back(view);
  return static_cast<int>(model.bufferViews.size()) - 1;
}

int addAccessor(tinygltf::Model& model, int view, int component, int type, size_t count) {
  tinygltf::Accessor a;
  a.bufferView = view;
  a.componentType = component;
  a.type = type;
  a.count = count;
  model.accessors.push_back(a);
  return static_cast<int>(model.accessors.size()) - 1;
}

Value::Object roomsExtras(const Scene& scene) {
  Value::Array rooms;
  for (const Room& r : scene.rooms) {
    Value::Array polygon;
    for (Vec2f p : r.polygon) {
      polygon.emplace_back(static_cast<double>(p.x));
      polygon.emplace_back(static_cast<double>(p.y));
    }
    Value::Object room;
    room["type"] = Value(r.type);
    room["polygon"] = Value(std::move(polygon));
    rooms.emplace_back(std::move(room));
  }
  Value::Object extras;
  extras["name"] = Value(scene.name);
  extras["ceiling_height"] = Value(static_cast<double>(scene.ceiling_height));
  extras["rooms"] = Value(std::move(rooms));
  return extras;
}

}  // namespace

void writeGlb(const Scene& scene, const fs::path& path) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "cow";
  model.buffers.emplace_back();

  tinygltf::Sampler repeat;
  repeat.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
  repeat.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
  repeat.wrapS = repeat.wrapT = TINYGLTF_TEXTURE_WRAP_REPEAT;
  model.samplers.push_back(repeat);
  for (const Texture& t : scene.textures) {
    // PNG bytes in the binary chunk, as a GLB should hold its images (not data URIs).
    const std::vector<uint8_t> png = encodePng({t.width, t.height, t.rgb});
    tinygltf::Image image;
    image.name = t.name;
    image.mimeType = "image/png";
    image.bufferView = addView(model, png.data(), png.size(), 0);
    model.images.push_back(std::move(image));
    tinygltf::Texture texture;
    texture.sampler = 0;
    texture.source = static_cast<int>(model.images.size()) - 1;
    model.textures.push_back(texture);
  }
  for (const Material& m : scene.materials) {
    tinygltf::Material g;
    g.name = m.name;
    g.pbrMetallicRoughness.baseColorFactor = {m.diffuse.x, m.diffuse.y, m.diffuse.z, m.opacity};
    g.pbrMetallicRoughness.metallicFactor = 0;
    g.pbrMetallicRoughness.roughnessFactor = 1;
    if (m.texture >= 0) g.pbrMetallicRoughness.baseColorTexture.index = m.texture;
    g.alphaMode = m.opacity < 1 ? "BLEND" : "OPAQUE";
    g.doubleSided = true;  // the engine draws both sides of every face
    model.materials.push_back(std::move(g));
  }

  // Each instance's triangles by material, in triangle order.
  const SceneMesh& mesh = scene.mesh;
  std::vector<std::map<int32_t, std::vector<size_t>>> by_instance(scene.instances.size());
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    by_instance[static_cast<size_t>(mesh.triangle_instance[t] - 1)][mesh.triangle_material[t]]
        .push_back(t);

  tinygltf::Scene root;
  root.name = scene.name;
  root.extras = Value(roomsExtras(scene));
  for (size_t i = 0; i < scene.instances.size(); ++i) {
    const Instance& inst = scene.instances[i];
    tinygltf::Node node;
    node.name = inst.name.empty() ? "instance " + std::to_string(inst.id) : inst.name;
    Value::Object extras;
    extras["instance"] = Value(inst.id);
    extras["category"] = Value(inst.category);
    extras["item_id"] = Value(inst.item_id);
    extras["room"] = Value(inst.room);
    node.extras = Value(std::move(extras));
    if (!by_instance[i].empty()) {
      tinygltf::Mesh m;
      m.name = node.name;
      for (const auto& [material, triangles] : by_instance[i]) {
        // The primitive's own vertices, in first-use order.
        std::unordered_map<uint32_t, uint32_t> local;
        std::vector<float> positions, uvs;
        std::vector<uint32_t> indices;
        Vec3f lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
        for (size_t t : triangles)
          for (uint32_t v : mesh.triangles[t]) {
            const auto [it, added] = local.emplace(v, static_cast<uint32_t>(local.size()));
            if (added) {
              const Vec3f p = mesh.positions[v];
              positions.insert(positions.end(), {p.x, p.y, p.z});
              uvs.insert(uvs.end(), {mesh.uvs[v].x, 1.0f - mesh.uvs[v].y});
              lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
              hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
            }
            indices.push_back(it->second);
          }
        const size_t n = local.size();
        tinygltf::Primitive prim;
        prim.mode = TINYGLTF_MODE_TRIANGLES;
        prim.material = material;
        const int pos = addAccessor(
            model,
            addView(model, positions.data(), positions.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
            TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, n);
        model.accessors[pos].minValues = {lo.x, lo.y, lo.z};  // required for POSITION
        model.accessors[pos].maxValues = {hi.x, hi.y, hi.z};
        prim.attributes["POSITION"] = pos;
        prim.attributes["TEXCOORD_0"] = addAccessor(
            model, addView(model, uvs.data(), uvs.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER),
            TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, n);
        prim.indices =
            addAccessor(model,
                        addView(model, indices.data(), indices.size() * 4,
                                TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
                        TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, indices.size());
        m.primitives.push_back(std::move(prim));
      }
      model.meshes.push_back(std::move(m));
      node.mesh = static_cast<int>(model.meshes.size()) - 1;
    }
    model.nodes.push_back(std::move(node));
    root.nodes.push_back(static_cast<int>(model.nodes.size()) - 1);
  }
  model.scenes.push_back(std::move(root));
  model.defaultScene = 0;

  // Written next to its place and renamed: a reader never sees half a file.
  const fs::path partial = uniqueTempPath(path);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToFile(&model, partial.string(), true, true, false, true)) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw Error(path.string(), "cannot be written");
  }
  std::error_code ec;
  fs::rename(partial, path, ec);
  if (ec) throw Error(path.string(), "cannot be written: " + ec.message());
}

namespace {

using Matrix = std::array<double, 16>;  // column-major, as glTF writes them

Matrix multiply(const Matrix& a, const Matrix& b) {
  Matrix m{};
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) m[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return m;
}

Matrix localMatrix(const tinygltf::Node& node) {
  if (node.matrix.size() == 16) {
    Matrix m;
    std::copy(node.matrix.begin(), node.matrix.end(), m.begin());
    return m;
  }
  const std::vector<double>& t = node.translation;
  const std::vector<double>& q = node.rotation;  // x, y, z, w
  const std::vector<double>& s = node.scale;
  const double x = q.size() == 4 ? q[0] : 0, y = q.size() == 4 ? q[1] : 0,
               z = q.size() == 4 ? q[2] : 0, w = q.size() == 4 ? q[3] : 1;
  const double sx = s.size() == 3 ? s[0] : 1, sy = s.size() == 3 ? s[1] : 1,
               sz = s.size() == 3 ? s[2] : 1;
  // T * R * S, column-major.
  Matrix m = {(1 - 2 * (y * y + z * z)) * sx, (2 * (x * y + z * w)) * sx,
              (2 * (x * z - y * w)) * sx,     0,
              (2 * (x * y - z * w)) * sy,     (1 - 2 * (x * x + z * z)) * sy,
              (2 * (y * z + x * w)) * sy,     0,
              (2 * (x * z + y * w)) * sz,     (2 * (y * z - x * w)) * sz,
              (1 - 2 * (x * x + y * y)) * sz, 0,
              t.size() == 3 ? t[0] : 0,       t.size() == 3 ? t[1] : 0,
              t.size() == 3 ? t[2] : 0,       1};
  return m;
}

class GlbReader {
 public:
  GlbReader(const tinygltf::Model& model, std::string where)
      : model_(model), where_(std::move(where)) {}

  Scene run();
  // Each vertex's COLOR_0 as 0xRRGGBB (0 where a primitive has none); empty when none has.
  std::vector<uint32_t> vertexColors(size_t vertices) const {
    if (vertex_colors_.empty()) return {};
    std::vector<uint32_t> c = vertex_colors_;
    c.resize(vertices, 0);
    return c;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw Error(where_, what); }
  // Element `k` of an accessor as `n` floats (normalized integers scaled to 0..1).
  // An accessor's elements, checked to lie inside their buffer.
  struct Elements {
    const unsigned char* base = nullptr;
    size_t stride = 0, count = 0;
    int type = 0, size = 0, components = 0;  // component type, its bytes, components per element
  };
  Elements elements(int accessor, const std::string& what) const;
  std::vector<float> floats(int accessor, int n, const std::string& what) const;
  int components(int accessor, const std::string& what) const;
  std::vector<uint32_t> indices(int accessor, size_t vertices, const std::string& what) const;
  void node(int index, const Matrix& parent, int depth);
  void materials();
  int32_t material(int index);

  const tinygltf::Model& model_;
  std::string where_;
  Scene scene_;
  int32_t default_material_ = -1;
  std::vector<uint32_t> vertex_colors_;  // 0xRRGGBB per vertex, where COLOR_0 gives one
  bool own_instances_ = false;           // every node names its instance (a file writeGlb wrote)
};

GlbReader::Elements GlbReader::elements(int accessor, const std::string& what) const {
  if (accessor < 0 || accessor >= static_cast<int>(model_.accessors.size()))
    fail(what + ": no accessor " + std::to_string(accessor));
  const tinygltf::Accessor& a = model_.accessors[static_cast<size_t>(accessor)];
  if (a.bufferView < 0 || a.bufferView >= static_cast<int>(model_.bufferViews.size()))
    fail(what + ": no buffer view (sparse accessors are not read)");
  const tinygltf::BufferView& view = model_.bufferViews[static_cast<size_t>(a.bufferView)];
  if (view.buffer < 0 || view.buffer >= static_cast<int>(model_.buffers.size()))
    fail(what + ": no buffer");
  const std::vector<unsigned char>& data = model_.buffers[static_cast<size_t>(view.buffer)].data;
  Elements e;
  e.type = a.componentType;
  e.size = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType));
  e.components = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type));
  if (e.size <= 0 || e.components <= 0) fail(what + ": unknown component type");
  const size_t element = static_cast<size_t>(e.size * e.components);
  e.stride = view.byteStride != 0 ? view.byteStride : element;
  e.count = a.count;
  // Counted before multiplied: a hostile count cannot wrap the bounds check.
  if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset ||
      a.byteOffset > view.byteLength ||
      (e.count > 0 && ((e.count - 1) > (view.byteLength - a.byteOffset) / e.stride ||
                       (e.count - 1) * e.stride + element > view.byteLength - a.byteOffset)))
    fail(what + ": accessor leaves its buffer");
  e.base = data.data() + view.byteOffset + a.byteOffset;
  return e;
}

std::vector<float> GlbReader::floats(int accessor, int n, const std::string& what) const {
  const Elements e = elements(accessor, what);
  if (e.components != n) fail(what + ": expected " + std::to_string(n) + " components");
  std::vector<float> out(e.count * static_cast<size_t>(n));
  for (size_t k = 0; k < e.count; ++k)
    for (int c = 0; c < n; ++c) {
      const unsigned char* p = e.base + k * e.stride + static_cast<size_t>(c * e.size);
      float v = 0;
      switch (e.type) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT:
          std::memcpy(&v, p, 4);
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          v = static_cast<float>(*p) / 255.0f;
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t u;
          std::memcpy(&u, p, 2);
          v = static_cast<float>(u) / 65535.0f;
          break;
        }
        default:
          fail(what + ": unsupported component type " + std::to_string(e.type));
      }
      if (!std::isfinite(v)) fail(what + ": a value is not finite");
      out[k * static_cast<size_t>(n) + static_cast<size_t>(c)] = v;
    }
  return out;
}

int GlbReader::components(int accessor, const std::string& what) const {
  return elements(accessor, what).components;
}

std::vector<uint32_t> GlbReader::indices(int accessor, size_t vertices,
                                         const std::string& what) const {
  std::vector<uint32_t> out;
  if (accessor < 0) {  // no indices: the vertices in order
    for (size_t v = 0; v < vertices; ++v) out.push_back(static_cast<uint32_t>(v));
    return out;
  }
  const Elements e = elements(accessor, what);
  const int size = e.size;
  if (e.components != 1 || (e.type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
                            e.type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                            e.type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
    fail(what + ": indices of an unknown type");
  const size_t stride = e.stride;
  const unsigned char* base = e.base;
  out.reserve(e.count);
  for (size_t k = 0; k < e.count; ++k) {
    uint32_t v = 0;
    if (size == 1) v = base[k * stride];
    if (size == 2) {
      uint16_t u;
      std::memcpy(&u, base + k * stride, 2);
      v = u;
    }
    if (size == 4) std::memcpy(&v, base + k * stride, 4);
    if (v >= vertices) fail(what + ": index " + std::to_string(v) + " beyond its vertices");
    out.push_back(v);
  }
  return out;
}

// Every image and material in file order, so that a file writeGlb wrote reads back with the
// same texture and material indices.
void GlbReader::materials() {
  for (size_t i = 0; i < model_.images.size(); ++i) {
    const tinygltf::Image& image = model_.images[i];
    const int channels = image.component;
    Texture tex;
    tex.name = image.name.empty() ? where_ + " image " + std::to_string(i) : image.name;
    const size_t pixels = static_cast<size_t>(std::max(image.width, 0)) *
                          static_cast<size_t>(std::max(image.height, 0));
    if (image.bits == 8 && channels >= 1 && channels <= 4 && pixels > 0 &&
        image.image.size() == pixels * static_cast<size_t>(channels)) {
      tex.width = image.width;
      tex.height = image.height;
      tex.rgb.resize(pixels * 3);
      for (size_t p = 0; p < pixels; ++p)
        for (size_t k = 0; k < 3; ++k)
          tex.rgb[p * 3 + k] =
              image.image[p * static_cast<size_t>(channels) + (channels >= 3 ? k : 0)];
    } else {
      logWarning(where_ + ": image " + std::to_string(i) +
                 " is not 8-bit RGB(A); what it textures is drawn plain");
    }
    scene_.textures.push_back(std::move(tex));
  }
  for (const tinygltf::Material& g : model_.materials) {
    Material m;
    m.name = g.name;
    m.diffuse = {1, 1, 1};
    const std::vector<double>& c = g.pbrMetallicRoughness.baseColorFactor;
    if (c.size() == 4) {
      m.diffuse = {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])};
      m.opacity = static_cast<float>(c[3]);
    }
    const int t = g.pbrMetallicRoughness.baseColorTexture.index;
    if (t >= 0 && t < static_cast<int>(model_.textures.size())) {
      const int source = model_.textures[static_cast<size_t>(t)].source;
      if (source >= 0 && source < static_cast<int>(scene_.textures.size()) &&
          !scene_.textures[static_cast<size_t>(source)].rgb.empty())
        m.texture = source;
    }
    scene_.materials.push_back(m);
  }
}

int32_t GlbReader::material(int index) {
  if (index >= 0 && index < static_cast<int>(model_.materials.size())) return index;
  // glTF's default material: plain white, added once when a primitive names none.
  if (default_material_ < 0) {
    Material m;
    m.name = "default";
    m.diffuse = {1, 1, 1};
    scene_.materials.push_back(m);
    default_material_ = static_cast<int32_t>(scene_.materials.size()) - 1;
  }
  return default_material_;
}

void GlbReader::node(int index, const Matrix& parent, int depth) {
  if (index < 0 || index >= static_cast<int>(model_.nodes.size()))
    fail("node " + std::to_string(index) + " does not exist");
  if (depth > 64) fail("nodes nest deeper than 64 (a cycle?)");
  const tinygltf::Node& n = model_.nodes[static_cast<size_t>(index)];
  const Matrix world = multiply(parent, localMatrix(n));
  if (n.mesh >= 0 || own_instances_) {
    Instance inst;
    inst.name = n.name;
    if (own_instances_) {
      inst.id = n.extras.Get("instance").GetNumberAsInt();
      inst.category = n.extras.Get("category").Get<std::string>();
      if (n.extras.Has("item_id") && n.extras.Get("item_id").IsString())
        inst.item_id = n.extras.Get("item_id").Get<std::string>();
      if (n.extras.Has("room") && n.extras.Get("room").IsNumber())
        inst.room = n.extras.Get("room").GetNumberAsInt();
    } else {
      inst.id = static_cast<int32_t>(scene_.instances.size()) + 1;
    }
    if (inst.id < 1 || inst.id > static_cast<int32_t>(model_.nodes.size()))
      fail("node '" + n.name + "': instance id " + std::to_string(inst.id) + " out of range");
    scene_.instances.push_back(inst);
  }
  if (n.mesh >= 0) {
    if (n.mesh >= static_cast<int>(model_.meshes.size()))
      fail("node '" + n.name + "': mesh " + std::to_string(n.mesh) + " does not exist");
    const tinygltf::Mesh& mesh = model_.meshes[static_cast<size_t>(n.mesh)];
    const int32_t id = scene_.instances.back().id;
    SceneMesh& out = scene_.mesh;
    for (size_t k = 0; k < mesh.primitives.size(); ++k) {
      const tinygltf::Primitive& prim = mesh.primitives[k];
      const std::string what = "mesh '" + mesh.name + "' primitive " + std::to_string(k);
      if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != -1) continue;  // points, lines
      const auto pos = prim.attributes.find("POSITION");
      if (pos == prim.attributes.end()) fail(what + ": no POSITION");
      const std::vector<float> p = floats(pos->second, 3, what + " POSITION");
      const size_t vertices = p.size() / 3;
      std::vector<float> uv;
      if (const auto t = prim.attributes.find("TEXCOORD_0"); t != prim.attributes.end()) {
        uv = floats(t->second, 2, what + " TEXCOORD_0");
        if (uv.size() / 2 != vertices) fail(what + ": TEXCOORD_0 and POSITION counts differ");
      }
      if (const auto c = prim.attributes.find("COLOR_0"); c != prim.attributes.end()) {
        const int n = components(c->second, what + " COLOR_0");
        if (n != 3 && n != 4) fail(what + ": COLOR_0 must be RGB or RGBA");
        const std::vector<float> rgb = floats(c->second, n, what + " COLOR_0");
        if (rgb.size() / static_cast<size_t>(n) != vertices)
          fail(what + ": COLOR_0 and POSITION counts differ");
        vertex_colors_.resize(out.positions.size(), 0);
        for (size_t v = 0; v < vertices; ++v) {
          uint32_t packed = 0;
          for (int k = 0; k < 3; ++k)
            packed = packed << 8 |
                     static_cast<uint32_t>(std::lround(
                         std::clamp(rgb[v * static_cast<size_t>(n) + static_cast<size_t>(k)], 0.0f,
                                    1.0f) *
                         255));
          vertex_colors_.push_back(packed);
        }
      }
      const std::vector<uint32_t> idx = indices(prim.indices, vertices, what);
      if (idx.size() % 3 != 0) fail(what + ": index count is not a multiple of 3");
      const uint32_t base = static_cast<uint32_t>(out.positions.size());
      for (size_t v = 0; v < vertices; ++v) {
        const double x = p[v * 3], y = p[v * 3 + 1], z = p[v * 3 + 2];
        out.positions.push_back(
            {static_cast<float>(world[0] * x + world[4] * y + world[8] * z + world[12]),
             static_cast<float>(world[1] * x + world[5] * y + world[9] * z + world[13]),
             static_cast<float>(world[2] * x + world[6] * y + world[10] * z + world[14])});
        out.uvs.push_back(uv.empty() ? Vec2f{} : Vec2f{uv[v * 2], 1.0f - uv[v * 2 + 1]});
      }
      const int32_t mat = material(prim.material);
      for (size_t t = 0; t < idx.size(); t += 3) {
        out.triangles.push_back({base + idx[t], base + idx[t + 1], base + idx[t + 2]});
        out.triangle_material.push_back(mat);
        out.triangle_instance.push_back(id);
      }
    }
  }
  for (int child : n.children) node(child, world, depth + 1);
}

Scene GlbReader::run() {
  const int root =
      model_.defaultScene >= 0 ? model_.defaultScene : (model_.scenes.empty() ? -1 : 0);
  if (root < 0 || root >= static_cast<int>(model_.scenes.size())) fail("holds no scene");
  const tinygltf::Scene& s = model_.scenes[static_cast<size_t>(root)];
  own_instances_ =
      !model_.nodes.empty() &&
      std::all_of(model_.nodes.begin(), model_.nodes.end(), [](const tinygltf::Node& n) {
        return n.extras.Has("instance") && n.extras.Get("instance").IsNumber() &&
               n.extras.Has("category") && n.extras.Get("category").IsString();
      });
  materials();
  const Matrix identity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  for (int n : s.nodes) node(n, identity, 0);
  // Instances by id: a file of our own numbers them 1..N without gaps.
  std::sort(scene_.instances.begin(), scene_.instances.end(),
            [](const Instance& a, const Instance& b) { return a.id < b.id; });
  for (size_t i = 0; i < scene_.instances.size(); ++i)
    if (scene_.instances[i].id != static_cast<int32_t>(i) + 1)
      fail("instance ids are not 1.." + std::to_string(scene_.instances.size()) + " once each");
  if (s.extras.Has("name") && s.extras.Get("name").IsString())
    scene_.name = s.extras.Get("name").Get<std::string>();
  if (s.extras.Has("ceiling_height") && s.extras.Get("ceiling_height").IsNumber())
    scene_.ceiling_height = static_cast<float>(s.extras.Get("ceiling_height").GetNumberAsDouble());
  if (s.extras.Has("rooms") && s.extras.Get("rooms").IsArray()) {
    const Value& rooms = s.extras.Get("rooms");
    for (size_t r = 0; r < rooms.ArrayLen(); ++r) {
      const Value& room = rooms.Get(static_cast<int>(r));
      Room out;
      if (room.Has("type") && room.Get("type").IsString())
        out.type = room.Get("type").Get<std::string>();
      const Value& poly = room.Get("polygon");
      for (size_t k = 0; poly.IsArray() && k + 1 < poly.ArrayLen(); k += 2)
        out.polygon.push_back(
            {static_cast<float>(poly.Get(static_cast<int>(k)).GetNumberAsDouble()),
             static_cast<float>(poly.Get(static_cast<int>(k + 1)).GetNumberAsDouble())});
      out.area = std::abs(signedArea2(out.polygon)) / 2;
      scene_.rooms.push_back(std::move(out));
    }
  }
  boundInstances(scene_);
  return std::move(scene_);
}

struct LoadedGlb {
  Scene scene;
  std::vector<uint32_t> colors;  // per vertex, 0xRRGGBB; empty without COLOR_0
};

LoadedGlb parseGlb(std::string_view bytes, const std::string& where) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  if (!loader.LoadBinaryFromMemory(&model, &err, &warn,
                                   reinterpret_cast<const unsigned char*>(bytes.data()),
                                   static_cast<unsigned int>(bytes.size()))) {
    std::string first = err.substr(0, err.find('\n'));
    if (first.empty()) first = "not a glTF binary (GLB) file";
    throw Error(where, first);
  }
  GlbReader reader(model, where);
  LoadedGlb out{reader.run(), {}};
  out.colors = reader.vertexColors(out.scene.mesh.positions.size());
  return out;
}

LoadedGlb loadGlb(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error(path.string(), "no such GLB file");
  const std::string bytes = readFileBytes(path);
  if (bytes.size() > std::numeric_limits<unsigned int>::max())
    throw Error(path.string(), "larger than 4 GB");
  LoadedGlb out = parseGlb(bytes, path.string());
  if (out.scene.name.empty()) out.scene.name = path.stem().string();
  return out;
}

struct ObjectRow {
  int32_t id = 0;
  uint32_t color = 0;  // 0xRRGGBB
  std::string name;    // the annotator's category, as written
};

// `id,RRGGBB,"category",region` rows after the header line; the category may hold commas.
std::vector<ObjectRow> readObjects(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "cannot open the semantic annotations");
  std::string line;
  std::getline(in, line);
  if (line.find("HM3D Semantic Annotations") == std::string::npos)
    throw Error(path.string(),
                "not HM3D semantic annotations (the first line must be "
                "\"HM3D Semantic Annotations\")");
  std::vector<ObjectRow> rows;
  std::map<uint32_t, size_t> by_color;
  for (int number = 2; std::getline(in, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const auto bad = [&](const std::string& what) {
      throw Error(path.string(), "line " + std::to_string(number) + ": " + what);
    };
    const size_t c1 = line.find(','), c2 = c1 == std::string::npos ? c1 : line.find(',', c1 + 1);
    const size_t q1 = c2 == std::string::npos ? c2 : line.find('"', c2 + 1);
    const size_t q2 = q1 == std::string::npos ? q1 : line.find('"', q1 + 1);
    if (c2 == std::string::npos || q1 != c2 + 1 || q2 == std::string::npos ||
        line.find(',', q2) != q2 + 1)
      bad("expected id,RRGGBB,\"category\",region");
    ObjectRow row;
    try {
      size_t used = 0;
      row.id = std::stoi(line.substr(0, c1), &used);
      if (used != c1 || row.id < 1) bad("the id must be a positive integer");
      std::string hex = line.substr(c1 + 1, c2 - c1 - 1);
      if (hex.rfind("0x", 0) == 0 || hex.rfind("0X", 0) == 0) hex = hex.substr(2);
      if (hex.size() != 6 || hex.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)
        bad("the colour must be 6 hexadecimal digits");
      row.color = static_cast<uint32_t>(std::stoul(hex, nullptr, 16));
      std::stoi(line.substr(q2 + 2), &used);
    } catch (const std::logic_error&) {
      bad("expected id,RRGGBB,\"category\",region");
    }
    row.name = line.substr(q1 + 1, q2 - q1 - 1);
    if (!by_color.emplace(row.color, rows.size()).second)
      bad("colour " + line.substr(c1 + 1, c2 - c1 - 1) + " paints two objects");
    rows.push_back(std::move(row));
  }
  return rows;
}

uint64_t centroidKey(int64_t x, int64_t y, int64_t z) {
  return (static_cast<uint64_t>(x) & 0x1FFFFF) << 42 | (static_cast<uint64_t>(y) & 0x1FFFFF) << 21 |
         (static_cast<uint64_t>(z) & 0x1FFFFF);
}

// A triangle's centroid in whole millimetres.
std::array<int64_t, 3> centroidMm(const SceneMesh& m, size_t t) {
  const Vec3f c = (m.positions[m.triangles[t][0]] + m.positions[m.triangles[t][1]] +
                   m.positions[m.triangles[t][2]]) *
                  (1.0f / 3);
  return {std::llround(c.x * 1000), std::llround(c.y * 1000), std::llround(c.z * 1000)};
}

// A triangle by its corners (to 0.1 mm, in either order): two meshes' same triangle has one key.
uint64_t cornersKey(const SceneMesh& m, size_t t) {
  std::array<uint64_t, 3> corners;
  for (int k = 0; k < 3; ++k) {
    const Vec3f p = m.positions[m.triangles[t][k]];
    corners[k] =
        centroidKey(std::llround(p.x * 1e4), std::llround(p.y * 1e4), std::llround(p.z * 1e4));
  }
  std::sort(corners.begin(), corners.end());
  uint64_t h = kFnvOffset;
  for (uint64_t c : corners) h = fnv1a(std::string_view(reinterpret_cast<const char*>(&c), 8), h);
  return h;
}

// The annotated objects become the scene's instances: each triangle takes the object whose
// colour paints the semantic mesh's triangle at the same place (centroids within 1 mm: the
// semantic mesh is the scene's geometry painted per object); the rest are "unannotated".
void annotate(Scene& scene, const GlbAnnotations& annotations) {
  const std::vector<ObjectRow> objects = readObjects(annotations.objects);
  std::map<uint32_t, int32_t> instance_of_color;  // -> instance id
  for (size_t i = 0; i < objects.size(); ++i)
    instance_of_color[objects[i].color] = static_cast<int32_t>(i) + 1;
  const LoadedGlb painted = loadGlb(annotations.mesh);
  if (painted.colors.empty())
    throw Error(annotations.mesh.string(), "has no vertex colours (COLOR_0) to paint the objects");
  // Instance id (0: unannotated) by corners, and by centroid for meshes tessellated apart.
  std::unordered_map<uint64_t, int32_t> by_corners, at;
  const SceneMesh& sm = painted.scene.mesh;
  for (size_t t = 0; t < sm.triangles.size(); ++t) {
    const auto it = instance_of_color.find(painted.colors[sm.triangles[t][0]]);
    const int32_t id = it == instance_of_color.end() ? 0 : it->second;
    const auto c = centroidMm(sm, t);
    by_corners.emplace(cornersKey(sm, t), id);
    at.emplace(centroidKey(c[0], c[1], c[2]), id);
  }
  const int32_t unannotated = static_cast<int32_t>(objects.size()) + 1;
  bool any_unannotated = false;
  SceneMesh& m = scene.mesh;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    const auto c = centroidMm(m, t);
    const auto exact = by_corners.find(cornersKey(m, t));
    int32_t id = exact != by_corners.end() ? exact->second : 0;
    for (int dx = -1; dx <= 1 && id == 0; ++dx)
      for (int dy = -1; dy <= 1 && id == 0; ++dy)
        for (int dz = -1; dz <= 1 && id == 0; ++dz)
          if (const auto it = at.find(centroidKey(c[0] + dx, c[1] + dy, c[2] + dz)); it != at.end())
            id = it->second;
    if (id == 0) {
      id = unannotated;
      any_unannotated = true;
    }
    m.triangle_instance[t] = id;
  }
  scene.instances.clear();
  for (size_t i = 0; i < objects.size(); ++i) {
    Instance inst;
    inst.id = static_cast<int32_t>(i) + 1;
    inst.name = objects[i].name;
    inst.category = habitatCategoryOf(objects[i].name);
    scene.instances.push_back(std::move(inst));
  }
  if (any_unannotated) {
    Instance inst;
    inst.id = unannotated;
    inst.name = "unannotated";
    scene.instances.push_back(std::move(inst));
  }
  boundInstances(scene);
}

}  // namespace

std::string habitatCategoryOf(std::string_view raw) {
  std::string s;
  for (char c : raw) s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  // The annotators' names for what the habitat vocabulary (and the navmesh's "floor") calls one
  // thing; exact names of the vocabulary map to themselves.
  static const std::map<std::string, std::string, std::less<>> kNames = {
      {"wall", "wall"},
      {"floor", "floor"},
      {"ceiling", "ceiling"},
      {"rug", "floor"},
      {"carpet", "floor"},
      {"mat", "floor"},
      {"floor mat", "floor"},
      {"door", "door"},
      {"chair", "chair"},
      {"armchair", "chair"},
      {"office chair", "chair"},
      {"dining chair", "chair"},
      {"desk chair", "chair"},
      {"table", "table"},
      {"dining table", "table"},
      {"coffee table", "table"},
      {"side table", "table"},
      {"desk", "table"},
      {"picture", "picture"},
      {"painting", "picture"},
      {"poster", "picture"},
      {"picture frame", "picture"},
      {"cabinet", "cabinet"},
      {"kitchen cabinet", "cabinet"},
      {"bathroom cabinet", "cabinet"},
      {"cushion", "cushion"},
      {"pillow", "cushion"},
      {"throw pillow", "cushion"},
      {"sofa", "sofa"},
      {"couch", "sofa"},
      {"bed", "bed"},
      {"chest of drawers", "chest_of_drawers"},
      {"chest_of_drawers", "chest_of_drawers"},
      {"dresser", "chest_of_drawers"},
      {"plant", "plant"},
      {"potted plant", "plant"},
      {"flower pot", "plant"},
      {"houseplant", "plant"},
      {"sink", "sink"},
      {"kitchen sink", "sink"},
      {"toilet", "toilet"},
      {"stool", "stool"},
      {"towel", "towel"},
      {"tv", "tv_monitor"},
      {"television", "tv_monitor"},
      {"tv_monitor", "tv_monitor"},
      {"tv monitor", "tv_monitor"},
      {"monitor", "tv_monitor"},
      {"shower", "shower"},
      {"bathtub", "bathtub"},
      {"bath tub", "bathtub"},
      {"counter", "counter"},
      {"kitchen counter", "counter"},
      {"countertop", "counter"},
      {"fireplace", "fireplace"},
      {"gym_equipment", "gym_equipment"},
      {"exercise equipment", "gym_equipment"},
      {"treadmill", "gym_equipment"},
      {"seating", "seating"},
      {"bench", "seating"},
      {"clothes", "clothes"},
      {"clothing", "clothes"}};
  const auto it = kNames.find(s);
  return it == kNames.end() ? std::string() : it->second;
}

std::optional<GlbAnnotations> annotationsBeside(const fs::path& glb) {
  std::string base = glb.stem().string();  // "X.basis" or "X"
  if (base.size() > 6 && base.ends_with(".basis")) base.resize(base.size() - 6);
  GlbAnnotations a{glb.parent_path() / (base + ".semantic.txt"),
                   glb.parent_path() / (base + ".semantic.glb")};
  std::error_code ec;
  if (!fs::exists(a.objects, ec)) return std::nullopt;
  return a;
}

Scene readGlbBytes(std::string_view bytes, const std::string& where) {
  return parseGlb(bytes, where).scene;
}

Scene readGlb(const fs::path& path, const std::optional<GlbAnnotations>& annotations) {
  Scene scene = loadGlb(path).scene;
  if (annotations) {
    annotate(scene, *annotations);
  } else if (std::none_of(scene.instances.begin(), scene.instances.end(),
                          [](const Instance& i) { return !i.category.empty(); })) {
    // Once per file: a world may load the same house many times.
    static std::mutex mutex;
    static std::set<std::string> said;
    const std::lock_guard<std::mutex> lock(mutex);
    if (said.insert(path.string()).second)
      logWarning(path.string() +
                 ": no object annotations (no X.semantic.txt beside it, no "
                 "categories in its nodes): navigable and renderable, with no goals");
  }
  return scene;
}

}  // namespace cow
