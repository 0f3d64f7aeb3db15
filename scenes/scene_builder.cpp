#include "scenes/scene_builder.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <unordered_map>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "scenes/polygon.hpp"

namespace cow {
namespace {

constexpr float kMinOpacity = 0.3f;  // below this a material is glass: not seen, not solid

struct TileMaterial {
  int32_t material = -1;
  float tile_w = 1, tile_h = 1;  // metres
};

class Builder {
 public:
  Builder(const HouseSpec& spec, const Catalog& catalog) : spec_(spec), catalog_(catalog) {}

  Scene run();

 private:
  TileMaterial tile(const std::string& texture_id, Vec3f colour);
  int32_t addTexture(const Texture& t);
  void quad(Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, Vec2f t0, Vec2f t1, Vec2f t2, Vec2f t3,
            int32_t material, int32_t instance);
  void floorAndCeiling(size_t room_index);
  void wall(const HouseWall& w);
  void wallBox(const HouseWall& w, float s0, float s1, float y0, float y1, float y1_end);
  void item(const PlacedItem& p);

  const HouseSpec& spec_;
  const Catalog& catalog_;
  Scene scene_;
  std::map<std::string, TileMaterial> tiles_;                  // by texture id and colour
  std::unordered_map<std::string, int32_t> texture_index_;     // by Texture::name
  std::unordered_map<const Model*, int32_t> model_materials_;  // first material of a model
  std::unordered_map<int32_t, std::vector<const SubmeshInstance*>> parts_;  // by host instance
};

int32_t Builder::addTexture(const Texture& t) {
  const std::string key = t.name + "@" + std::to_string(t.width) + "x" + std::to_string(t.height);
  const auto it = texture_index_.find(key);
  if (it != texture_index_.end()) return it->second;
  const int32_t index = static_cast<int32_t>(scene_.textures.size());
  scene_.textures.push_back(t);
  texture_index_.emplace(key, index);
  return index;
}

TileMaterial Builder::tile(const std::string& texture_id, Vec3f colour) {
  const std::string key = texture_id + "|" + std::to_string(colour.x) + "," +
                          std::to_string(colour.y) + "," + std::to_string(colour.z);
  const auto it = tiles_.find(key);
  if (it != tiles_.end()) return it->second;
  TileMaterial tm;
  Material m;
  m.name = texture_id.empty() ? "plain" : texture_id;
  m.diffuse = colour;
  if (!texture_id.empty()) {
    const Catalog::TileTexture* info = nullptr;
    for (const Catalog::TileTexture& t : catalog_.textures())
      if (t.id == texture_id) info = &t;
    std::shared_ptr<const Texture> image = info ? catalog_.texture(texture_id) : nullptr;
    if (info == nullptr || image == nullptr || image->width <= 0 || image->height <= 0) {
      logWarning(spec_.name() + ": texture " + texture_id + " missing, using a plain colour");
    } else {
      m.texture = addTexture(*image);
      m.diffuse = {1, 1, 1};
      tm.tile_w = info->width_m > 0 ? info->width_m : 1;
      tm.tile_h = info->height_m > 0 ? info->height_m : 1;
    }
  }
  tm.material = static_cast<int32_t>(scene_.materials.size());
  scene_.materials.push_back(std::move(m));
  tiles_.emplace(key, tm);
  return tm;
}

// Two triangles p0 p1 p2, p0 p2 p3 (counter-clockwise seen from the side the face shows).
void Builder::quad(Vec3f p0, Vec3f p1, Vec3f p2, Vec3f p3, Vec2f t0, Vec2f t1, Vec2f t2, Vec2f t3,
                   int32_t material, int32_t instance) {
  SceneMesh& m = scene_.mesh;
  const uint32_t base = static_cast<uint32_t>(m.positions.size());
  m.positions.insert(m.positions.end(), {p0, p1, p2, p3});
  m.uvs.insert(m.uvs.end(), {t0, t1, t2, t3});
  m.triangles.push_back({base, base + 1, base + 2});
  m.triangles.push_back({base, base + 2, base + 3});
  m.triangle_material.insert(m.triangle_material.end(), {material, material});
  m.triangle_instance.insert(m.triangle_instance.end(), {instance, instance});
}

void Builder::floorAndCeiling(size_t room_index) {
  const HouseRoom& r = spec_.rooms[room_index];
  const TileMaterial floor = tile(r.floor_texture, r.floor_color.value_or(Vec3f{0.6f, 0.5f, 0.4f}));
  const TileMaterial ceiling = tile("", r.ceiling_color.value_or(Vec3f{0.92f, 0.92f, 0.9f}));
  SceneMesh& m = scene_.mesh;
  const float h = spec_.ceiling_height;
  // The polygon is counter-clockwise seen from above: its triangles face up (+Y).
  const uint32_t fb = static_cast<uint32_t>(m.positions.size());
  for (Vec2f p : r.polygon) {
    m.positions.push_back({p.x, 0, p.y});
    m.uvs.push_back({p.x / floor.tile_w, p.y / floor.tile_h});
  }
  const uint32_t cb = static_cast<uint32_t>(m.positions.size());
  for (Vec2f p : r.polygon) {
    m.positions.push_back({p.x, h, p.y});
    m.uvs.push_back({p.x, p.y});
  }
  const auto triangles = triangulatePolygon(r.polygon);
  float covered2 = 0;
  for (const auto& t : triangles)
    covered2 +=
        std::abs(signedArea2(std::array{r.polygon[t[0]], r.polygon[t[1]], r.polygon[t[2]]}));
  if (covered2 < 0.99f * std::abs(signedArea2(r.polygon)))
    logWarning(spec_.name() + ": room " + std::to_string(room_index) +
               "'s outline crosses itself; its floor has holes");
  for (const auto& t : triangles) {
    m.triangles.push_back({fb + t[0], fb + t[1], fb + t[2]});
    m.triangle_material.push_back(floor.material);
    m.triangle_instance.push_back(r.floor_instance);
    m.triangles.push_back({cb + t[0], cb + t[2], cb + t[1]});  // reversed: the ceiling faces down
    m.triangle_material.push_back(ceiling.material);
    m.triangle_instance.push_back(r.ceiling_instance);
  }
}

// One solid box of a wall: [s0, s1] metres along it from `a`, [y0, top] up, the whole
// thickness, its top at y1 over s0 and y1_end over s1 (a sloping wall's).
void Builder::wallBox(const HouseWall& w, float s0, float s1, float y0, float y1, float y1_end) {
  const Vec2f d = w.b - w.a;
  const float len = length(d);
  const Vec2f u = d * (1.0f / len);
  const Vec2f n = {-u.y, u.x};  // towards rooms[0]
  const float ht = w.thickness / 2;
  const Vec3f colour = {0.85f, 0.84f, 0.8f};
  const TileMaterial side0 =
      tile(w.rooms[0] >= 0 ? spec_.rooms[w.rooms[0]].wall_texture : std::string(),
           w.colors[0].value_or(colour));
  const TileMaterial side1 =
      tile(w.rooms[1] >= 0 ? spec_.rooms[w.rooms[1]].wall_texture : std::string(),
           w.colors[1].value_or(colour));
  const TileMaterial& edge = w.rooms[0] >= 0 ? side0 : side1;
  auto at = [&](float s, float off, float y) {
    const Vec2f p = w.a + u * s + n * off;
    return Vec3f{p.x, y, p.y};
  };
  // Texture coordinates: world position along the face / tile size, height / tile height.
  auto uv = [&](const TileMaterial& t, Vec3f p, Vec2f axis) {
    return Vec2f{(p.x * axis.x + p.z * axis.y) / t.tile_w, p.y / t.tile_h};
  };
  const int32_t id = w.instance;
  {  // the face towards rooms[0] (+n), seen from +n
    const Vec3f p0 = at(s1, ht, y0), p1 = at(s0, ht, y0), p2 = at(s0, ht, y1),
                p3 = at(s1, ht, y1_end);
    const Vec2f ax = u * -1.0f;
    quad(p0, p1, p2, p3, uv(side0, p0, ax), uv(side0, p1, ax), uv(side0, p2, ax), uv(side0, p3, ax),
         side0.material, id);
  }
  {  // the face towards rooms[1] (-n)
    const Vec3f p0 = at(s0, -ht, y0), p1 = at(s1, -ht, y0), p2 = at(s1, -ht, y1_end),
                p3 = at(s0, -ht, y1);
    quad(p0, p1, p2, p3, uv(side1, p0, u), uv(side1, p1, u), uv(side1, p2, u), uv(side1, p3, u),
         side1.material, id);
  }
  {  // end caps (the jambs of a door opening), facing -u at s0 and +u at s1
    const Vec3f a0 = at(s0, ht, y0), a1 = at(s0, -ht, y0), a2 = at(s0, -ht, y1),
                a3 = at(s0, ht, y1);
    quad(a0, a1, a2, a3, uv(edge, a0, n), uv(edge, a1, n), uv(edge, a2, n), uv(edge, a3, n),
         edge.material, id);
    const Vec3f b0 = at(s1, -ht, y0), b1 = at(s1, ht, y0), b2 = at(s1, ht, y1_end),
                b3 = at(s1, -ht, y1_end);
    quad(b0, b1, b2, b3, uv(edge, b0, n), uv(edge, b1, n), uv(edge, b2, n), uv(edge, b3, n),
         edge.material, id);
  }
  {  // top (up) and bottom (down, the lintel's underside over a door)
    const Vec3f t0 = at(s0, -ht, y1), t1 = at(s1, -ht, y1_end), t2 = at(s1, ht, y1_end),
                t3 = at(s0, ht, y1);
    auto flat = [&](Vec3f p) { return Vec2f{p.x / edge.tile_w, p.z / edge.tile_h}; };
    quad(t0, t3, t2, t1, flat(t0), flat(t3), flat(t2), flat(t1), edge.material, id);
    const Vec3f b0 = at(s0, -ht, y0), b1 = at(s1, -ht, y0), b2 = at(s1, ht, y0),
                b3 = at(s0, ht, y0);
    quad(b0, b1, b2, b3, flat(b0), flat(b1), flat(b2), flat(b3), edge.material, id);
  }
}

void Builder::wall(const HouseWall& w) {
  const float len = length(w.b - w.a);
  const float height_b = w.height_b.value_or(w.height);
  if (!(len > 1e-4f) || !(w.thickness > 0) || !(w.height > 0) || !(height_b > 0))
    throw Error(spec_.name(), "wall " + std::to_string(w.instance) + " is degenerate");
  const auto top = [&](float s) { return w.height + (height_b - w.height) * (s / len); };
  float s = 0;
  std::vector<HouseDoor> doors = w.doors;
  std::sort(doors.begin(), doors.end(),
            [](const HouseDoor& a, const HouseDoor& b) { return a.offset < b.offset; });
  for (const HouseDoor& d : doors) {
    const float d0 = d.offset - d.width / 2, d1 = d.offset + d.width / 2;
    if (d0 < s - 1e-4f || d1 > len + 1e-4f || !(d.width > 0) || !(d.height > d.sill))
      throw Error(spec_.name(), "wall " + std::to_string(w.instance) +
                                    ": door openings overlap or leave the wall");
    if (d0 > s) wallBox(w, s, d0, 0, top(s), top(d0));
    if (d.sill > 0) wallBox(w, d0, d1, 0, d.sill, d.sill);
    // Under a sloping top an opening may reach above the wall at one end: no lintel there.
    if (d.height < std::min(top(d0), top(d1))) wallBox(w, d0, d1, d.height, top(d0), top(d1));
    s = d1;
  }
  if (s < len) wallBox(w, s, len, 0, top(s), top(len));
}

// Loads, fits and places one catalog model; triangles of its sub-mesh parts get their ids.
void Builder::item(const PlacedItem& p) {
  std::shared_ptr<const Model> model = catalog_.model(p.item_id);
  if (model == nullptr) {
    logWarning(spec_.name() + ": " + p.item_id + " has no model, instance " +
               std::to_string(p.instance) + " left empty");
    return;
  }
  if (model->triangles.empty()) return;
  // A model's materials are shared by its placements, unless a placement recolours them.
  const bool recoloured = p.color.has_value() || !p.materials.empty();
  const auto known = model_materials_.find(model.get());
  int32_t material_base;
  if (known != model_materials_.end() && !recoloured) {
    material_base = known->second;
  } else {
    material_base = static_cast<int32_t>(scene_.materials.size());
    for (const Material& src : model->materials) {
      Material m = src;
      if (src.texture >= 0 && src.texture < static_cast<int32_t>(model->textures.size()))
        m.texture = addTexture(model->textures[src.texture]);
      else
        m.texture = -1;
      // As Sweet Home 3D paints a piece: its colour replaces every material's and texture.
      const auto named =
          std::find_if(p.materials.begin(), p.materials.end(),
                       [&](const MaterialColor& mc) { return mc.material == src.name; });
      if (p.color || named != p.materials.end()) {
        m.diffuse = p.color ? *p.color : named->color;
        m.texture = -1;
      }
      scene_.materials.push_back(std::move(m));
    }
    if (!recoloured) model_materials_.emplace(model.get(), material_base);
  }
  // Which triangles belong to a part: match group or material names exactly.
  std::vector<int32_t> group_instance(model->group_names.size(), 0);
  std::vector<int32_t> material_instance(model->materials.size(), 0);
  if (const auto it = parts_.find(p.instance); it != parts_.end()) {
    for (const SubmeshInstance* s : it->second) {
      bool matched = false;
      const bool by_group = s->selector == "og";
      const std::vector<std::string>& names =
          by_group ? model->group_names : std::vector<std::string>();
      for (size_t g = 0; by_group && g < names.size(); ++g)
        if (std::find(s->parts.begin(), s->parts.end(), names[g]) != s->parts.end()) {
          group_instance[g] = s->instance;
          matched = true;
        }
      for (size_t k = 0; !by_group && k < model->materials.size(); ++k)
        if (std::find(s->parts.begin(), s->parts.end(), model->materials[k].name) !=
            s->parts.end()) {
          material_instance[k] = s->instance;
          matched = true;
        }
      if (!matched)
        logWarning(spec_.name() + ": " + p.item_id + " has no " +
                   (by_group ? "group" : "material") + " named like part instance " +
                   std::to_string(s->instance));
    }
  }
  // Fit: bottom centre of the model's box at the origin, scaled to the placed size, turned by
  // the yaw about +Y, moved to the placed position.
  std::vector<Vec3f> turned;  // the model under the placement's own model_rotation
  if (p.model_rotation) {
    const std::array<float, 9>& r = *p.model_rotation;
    turned.reserve(model->positions.size());
    for (Vec3f v : model->positions)
      turned.push_back({r[0] * v.x + r[1] * v.y + r[2] * v.z, r[3] * v.x + r[4] * v.y + r[5] * v.z,
                        r[6] * v.x + r[7] * v.y + r[8] * v.z});
  }
  const std::vector<Vec3f>& positions = p.model_rotation ? turned : model->positions;
  Aabb box;
  for (Vec3f v : positions) box.extend(v);
  const Vec3f ext = box.size();
  const Vec3f scale = {ext.x > 1e-6f ? p.size.x / ext.x : 1.0f,
                       ext.y > 1e-6f ? p.size.y / ext.y : 1.0f,
                       ext.z > 1e-6f ? p.size.z / ext.z : 1.0f};
  const Vec3f origin = {0.5f * (box.lo.x + box.hi.x), box.lo.y, 0.5f * (box.lo.z + box.hi.z)};
  const float c = std::cos(p.yaw), s = std::sin(p.yaw);
  SceneMesh& m = scene_.mesh;
  const uint32_t base = static_cast<uint32_t>(m.positions.size());
  int32_t fallback = -1;  // plain material for triangles the OBJ gave none
  const float mirror = p.mirrored ? -1.0f : 1.0f;
  for (size_t i = 0; i < positions.size(); ++i) {
    Vec3f v = (positions[i] - origin) * scale;
    v.x *= mirror;
    m.positions.push_back(
        {p.position.x + c * v.x + s * v.z, p.position.y + v.y, p.position.z - s * v.x + c * v.z});
    m.uvs.push_back(i < model->uvs.size() ? model->uvs[i] : Vec2f{});
  }
  for (size_t t = 0; t < model->triangles.size(); ++t) {
    const int32_t mat = model->triangle_material[t];
    if (mat >= 0 && mat < static_cast<int32_t>(model->materials.size()) &&
        model->materials[mat].opacity < kMinOpacity)
      continue;
    int32_t id = p.instance;
    const int32_t g = t < model->triangle_group.size() ? model->triangle_group[t] : -1;
    if (g >= 0 && g < static_cast<int32_t>(group_instance.size()) && group_instance[g] != 0)
      id = group_instance[g];
    if (mat >= 0 && mat < static_cast<int32_t>(material_instance.size()) &&
        material_instance[mat] != 0)
      id = material_instance[mat];
    const auto& tri = model->triangles[t];
    if (p.mirrored)  // a mirror turns the winding: keep faces facing out
      m.triangles.push_back({base + tri[0], base + tri[2], base + tri[1]});
    else
      m.triangles.push_back({base + tri[0], base + tri[1], base + tri[2]});
    if (mat < 0 && fallback < 0)
      fallback = tile("", p.color.value_or(Vec3f{0.7f, 0.7f, 0.7f})).material;
    m.triangle_material.push_back(mat >= 0 ? material_base + mat : fallback);
    m.triangle_instance.push_back(id);
  }
}

Scene Builder::run() {
  scene_.name = spec_.name();
  scene_.ceiling_height = spec_.ceiling_height;
  const int32_t n = spec_.maxInstance();
  scene_.instances.resize(static_cast<size_t>(n));
  for (int32_t i = 0; i < n; ++i) scene_.instances[i].id = i + 1;
  auto instance = [&](int32_t id) -> Instance& {
    if (id < 1 || id > n)
      throw Error(spec_.name(), "instance id " + std::to_string(id) + " out of range");
    return scene_.instances[id - 1];
  };
  for (size_t r = 0; r < spec_.rooms.size(); ++r) {
    const HouseRoom& hr = spec_.rooms[r];
    Room room;
    room.type = hr.type;
    room.polygon = hr.polygon;
    room.area = std::abs(signedArea2(hr.polygon)) / 2;
    scene_.rooms.push_back(std::move(room));
    Instance& f = instance(hr.floor_instance);
    f.category = "floor";
    f.name = hr.type + " floor";
    f.room = static_cast<int32_t>(r);
    Instance& c = instance(hr.ceiling_instance);
    c.category = "ceiling";
    c.name = hr.type + " ceiling";
    c.room = static_cast<int32_t>(r);
  }
  for (const HouseWall& w : spec_.walls) {
    Instance& i = instance(w.instance);
    i.category = "wall";
    i.name = "wall";
  }
  for (const PlacedItem& p : spec_.items) {
    Instance& i = instance(p.instance);
    i.category = p.category;
    i.item_id = p.item_id;
    const CatalogItem* ci = catalog_.find(p.item_id);
    i.name = ci != nullptr ? ci->name : p.item_id;
    i.room = p.room;
  }
  for (const SubmeshInstance& s : spec_.submeshes) {
    Instance& i = instance(s.instance);
    const Instance& host = instance(s.item_instance);
    i.category = s.category;
    i.item_id = host.item_id;
    i.name = host.name + " (" + s.category + ")";
    i.room = host.room;
    parts_[s.item_instance].push_back(&s);
  }
  for (size_t r = 0; r < spec_.rooms.size(); ++r) floorAndCeiling(r);
  for (const HouseWall& w : spec_.walls) wall(w);
  for (const PlacedItem& p : spec_.items) item(p);
  boundInstances(scene_);
  return std::move(scene_);
}

}  // namespace

Scene buildScene(const HouseSpec& spec, const Catalog& catalog) {
  return Builder(spec, catalog).run();
}

uint64_t meshChecksum(const SceneMesh& mesh) {
  uint64_t h = 0xCBF29CE484222325ull;
  auto bytes = [&](const void* data, size_t n) {
    const auto* p = static_cast<const uint8_t*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 0x100000001B3ull;
  };
  bytes(mesh.positions.data(), mesh.positions.size() * sizeof(Vec3f));
  bytes(mesh.uvs.data(), mesh.uvs.size() * sizeof(Vec2f));
  bytes(mesh.triangles.data(), mesh.triangles.size() * sizeof(mesh.triangles[0]));
  bytes(mesh.triangle_material.data(), mesh.triangle_material.size() * sizeof(int32_t));
  bytes(mesh.triangle_instance.data(), mesh.triangle_instance.size() * sizeof(int32_t));
  return h;
}

}  // namespace cow
