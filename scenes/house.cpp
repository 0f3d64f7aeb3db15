#include "scenes/house.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <span>
#include <sstream>

#include "engine/config.hpp"
#include "engine/error.hpp"
#include "engine/shared_files.hpp"
#include "json/json.hpp"
#include "scenes/categories.hpp"

namespace cow {
namespace {

// Metres are written to 0.1 mm, radians to 1e-6: the shortest round-trip form of the rounded
// double is then short and the same on every machine.
double metres(float v) { return std::round(static_cast<double>(v) * 1e4) / 1e4; }
double radians(float v) { return std::round(static_cast<double>(v) * 1e6) / 1e6; }

Json vec2(Vec2f v) { return Json::array({metres(v.x), metres(v.y)}); }
Json vec3(Vec3f v) { return Json::array({metres(v.x), metres(v.y), metres(v.z)}); }

// Optional fields are written only when set: generated houses never set them.
void putColor(Json& o, const char* key, const HouseColor& c) {
  if (c) o[key] = vec3(*c);
}

// [r, g, b], each 0..1; nullopt for anything else.
HouseColor colorOf(const Json& j) {
  if (!j.is_array() || j.size() != 3) return std::nullopt;
  Vec3f c;
  float* out[3] = {&c.x, &c.y, &c.z};
  for (size_t k = 0; k < 3; ++k) {
    if (!j[k].is_number()) return std::nullopt;
    const double v = j[k].get<double>();
    if (!(v >= 0 && v <= 1)) return std::nullopt;
    *out[k] = static_cast<float>(v);
  }
  return c;
}

Vec3f requiredColor(const JsonFields& r, const std::string& key) {
  const HouseColor c = colorOf(r.at(key));
  if (!c) r.fail(key, "expected [r, g, b] with components 0..1");
  return *c;
}

HouseColor readColor(const JsonFields& r, const std::string& key) {
  if (!r.has(key)) return std::nullopt;
  return requiredColor(r, key);
}

void checkCategory(const JsonFields& fields, std::span<const std::string_view> categories,
                   const std::string& category) {
  if (std::find(categories.begin(), categories.end(), category) == categories.end())
    fields.fail("category", "'" + category + "' is not a category of the house's preset");
}

}  // namespace

std::string HouseSpec::name() const { return preset + "/" + split + "/" + std::to_string(index); }

int32_t HouseSpec::maxInstance() const {
  int32_t m = 0;
  for (const HouseRoom& r : rooms) m = std::max({m, r.floor_instance, r.ceiling_instance});
  for (const HouseWall& w : walls) m = std::max(m, w.instance);
  for (const PlacedItem& p : items) m = std::max(m, p.instance);
  for (const SubmeshInstance& s : submeshes) m = std::max(m, s.instance);
  return m;
}

namespace {
bool eq(Vec2f a, Vec2f b) { return a.x == b.x && a.y == b.y; }
bool eq(Vec3f a, Vec3f b) { return a.x == b.x && a.y == b.y && a.z == b.z; }
bool eq(const HouseColor& a, const HouseColor& b) {
  return a.has_value() == b.has_value() && (!a || eq(*a, *b));
}
}  // namespace

bool operator==(const HouseDoor& a, const HouseDoor& b) {
  return a.offset == b.offset && a.width == b.width && a.height == b.height && a.sill == b.sill;
}
bool operator==(const MaterialColor& a, const MaterialColor& b) {
  return a.material == b.material && eq(a.color, b.color);
}
bool operator==(const HouseRoom& a, const HouseRoom& b) {
  return a.type == b.type &&
         std::equal(a.polygon.begin(), a.polygon.end(), b.polygon.begin(), b.polygon.end(),
                    [](Vec2f p, Vec2f q) { return eq(p, q); }) &&
         a.floor_texture == b.floor_texture && a.wall_texture == b.wall_texture &&
         a.floor_instance == b.floor_instance && a.ceiling_instance == b.ceiling_instance &&
         eq(a.floor_color, b.floor_color) && eq(a.ceiling_color, b.ceiling_color);
}
bool operator==(const HouseWall& a, const HouseWall& b) {
  return eq(a.a, b.a) && eq(a.b, b.b) && a.thickness == b.thickness && a.height == b.height &&
         a.height_b == b.height_b && a.rooms == b.rooms && a.doors == b.doors &&
         a.instance == b.instance && eq(a.colors[0], b.colors[0]) && eq(a.colors[1], b.colors[1]);
}
bool operator==(const PlacedItem& a, const PlacedItem& b) {
  return a.instance == b.instance && a.item_id == b.item_id && a.category == b.category &&
         a.role == b.role && a.room == b.room && eq(a.position, b.position) && a.yaw == b.yaw &&
         eq(a.size, b.size) && a.support == b.support && a.mirrored == b.mirrored &&
         a.model_rotation == b.model_rotation && eq(a.color, b.color) && a.materials == b.materials;
}
bool operator==(const SubmeshInstance& a, const SubmeshInstance& b) {
  return a.instance == b.instance && a.item_instance == b.item_instance &&
         a.category == b.category && a.selector == b.selector && a.parts == b.parts;
}
bool operator==(const HouseSpec& a, const HouseSpec& b) {
  return a.version == b.version && a.preset == b.preset && a.split == b.split &&
         a.index == b.index && a.seed == b.seed && a.ceiling_height == b.ceiling_height &&
         a.rooms == b.rooms && a.walls == b.walls && a.items == b.items &&
         a.submeshes == b.submeshes && a.source == b.source;
}

std::string houseToJson(const HouseSpec& spec) {
  Json j;
  j["version"] = spec.version;
  j["preset"] = spec.preset;
  j["split"] = spec.split;
  j["index"] = spec.index;
  j["seed"] = spec.seed;
  j["ceiling_height"] = metres(spec.ceiling_height);
  if (!spec.source.empty()) j["source"] = spec.source;
  Json rooms = Json::array();
  for (const HouseRoom& r : spec.rooms) {
    Json o;
    o["type"] = r.type;
    Json poly = Json::array();
    for (Vec2f p : r.polygon) poly.push_back(vec2(p));
    o["polygon"] = std::move(poly);
    o["floor_texture"] = r.floor_texture;
    o["wall_texture"] = r.wall_texture;
    o["floor_instance"] = r.floor_instance;
    o["ceiling_instance"] = r.ceiling_instance;
    putColor(o, "floor_color", r.floor_color);
    putColor(o, "ceiling_color", r.ceiling_color);
    rooms.push_back(std::move(o));
  }
  j["rooms"] = std::move(rooms);
  Json walls = Json::array();
  for (const HouseWall& w : spec.walls) {
    Json o;
    o["instance"] = w.instance;
    o["a"] = vec2(w.a);
    o["b"] = vec2(w.b);
    o["thickness"] = metres(w.thickness);
    o["height"] = metres(w.height);
    if (w.height_b) o["height_b"] = metres(*w.height_b);
    o["rooms"] = Json::array({w.rooms[0], w.rooms[1]});
    Json doors = Json::array();
    for (const HouseDoor& d : w.doors) {
      Json door{
          {"offset", metres(d.offset)}, {"width", metres(d.width)}, {"height", metres(d.height)}};
      if (d.sill != 0) door["sill"] = metres(d.sill);
      doors.push_back(std::move(door));
    }
    o["doors"] = std::move(doors);
    if (w.colors[0] || w.colors[1]) {
      Json colors = Json::array();
      for (const HouseColor& c : w.colors) colors.push_back(c ? vec3(*c) : Json());
      o["colors"] = std::move(colors);
    }
    walls.push_back(std::move(o));
  }
  j["walls"] = std::move(walls);
  Json items = Json::array();
  for (const PlacedItem& p : spec.items) {
    Json o;
    o["instance"] = p.instance;
    o["item_id"] = p.item_id;
    o["category"] = p.category;
    o["role"] = p.role;
    o["room"] = p.room;
    o["position"] = vec3(p.position);
    o["yaw"] = radians(p.yaw);
    o["size"] = vec3(p.size);
    o["support"] = p.support;
    if (p.mirrored) o["mirrored"] = true;
    if (p.model_rotation) {
      Json m = Json::array();
      for (float v : *p.model_rotation) m.push_back(radians(v));
      o["model_rotation"] = std::move(m);
    }
    putColor(o, "color", p.color);
    if (!p.materials.empty()) {
      Json mats = Json::array();
      for (const MaterialColor& mc : p.materials)
        mats.push_back(Json{{"material", mc.material}, {"color", vec3(mc.color)}});
      o["materials"] = std::move(mats);
    }
    items.push_back(std::move(o));
  }
  j["items"] = std::move(items);
  Json subs = Json::array();
  for (const SubmeshInstance& s : spec.submeshes) {
    Json o;
    o["instance"] = s.instance;
    o["item_instance"] = s.item_instance;
    o["category"] = s.category;
    o["selector"] = s.selector;
    o["parts"] = s.parts;
    subs.push_back(std::move(o));
  }
  j["submeshes"] = std::move(subs);
  return prettyJson(j, 72, 1) + "\n";
}

HouseSpec houseFromJson(const std::string& text, const std::string& where) {
  const Json j = parseJson(text, where);
  const JsonFields root(j, "", where);
  HouseSpec spec;
  spec.version = root.i32("version");
  if (spec.version != kHouseFormatVersion)
    root.fail("version", "unsupported format version " + std::to_string(spec.version) +
                             " (this build reads " + std::to_string(kHouseFormatVersion) + ")");
  spec.preset = root.str("preset");
  const std::vector<std::string>& presets = presetNames();
  if (std::find(presets.begin(), presets.end(), spec.preset) == presets.end())
    root.fail("preset", "unknown preset '" + spec.preset + "'");
  spec.split = root.str("split");
  spec.index = root.i32("index");
  spec.seed = root.u64("seed");
  spec.ceiling_height = root.flt("ceiling_height");
  if (root.has("source")) spec.source = root.str("source");
  // Beyond 2..20 m no agent stands in it (the camera is at 0.88 m) or no house is that tall.
  if (!(spec.ceiling_height >= 2.0f && spec.ceiling_height <= 20.0f))
    root.fail("ceiling_height", "must be 2..20 m");
  const Json& rooms = root.array("rooms");
  for (size_t i = 0; i < rooms.size(); ++i) {
    const JsonFields r = root.element(rooms[i], indexed("rooms", i));
    HouseRoom room;
    room.type = r.str("type");
    const Json& poly = r.array("polygon");
    for (size_t k = 0; k < poly.size(); ++k) {
      const Json& p = poly[k];
      // Finite as floats: 1e55 is a finite double but an infinite float.
      const auto finite = [](const Json& x) {
        return x.is_number() && std::isfinite(static_cast<float>(x.get<double>()));
      };
      if (!p.is_array() || p.size() != 2 || !finite(p[0]) || !finite(p[1]))
        r.fail(indexed("polygon", k), "expected [x, z]");
      room.polygon.push_back(
          {static_cast<float>(p[0].get<double>()), static_cast<float>(p[1].get<double>())});
    }
    if (room.polygon.size() < 3) r.fail("polygon", "needs at least 3 points");
    room.floor_texture = r.str("floor_texture");
    room.wall_texture = r.str("wall_texture");
    room.floor_instance = r.i32("floor_instance");
    room.ceiling_instance = r.i32("ceiling_instance");
    room.floor_color = readColor(r, "floor_color");
    room.ceiling_color = readColor(r, "ceiling_color");
    spec.rooms.push_back(std::move(room));
  }
  const int32_t room_count = static_cast<int32_t>(spec.rooms.size());
  const Json& walls = root.array("walls");
  for (size_t i = 0; i < walls.size(); ++i) {
    const JsonFields r = root.element(walls[i], indexed("walls", i));
    HouseWall w;
    w.instance = r.i32("instance");
    w.a = r.v2("a");
    w.b = r.v2("b");
    w.thickness = r.flt("thickness");
    w.height = r.flt("height");
    if (r.has("height_b")) w.height_b = r.flt("height_b");
    const Json& wr = r.array("rooms");
    if (wr.size() != 2 || !wr[0].is_number_integer() || !wr[1].is_number_integer())
      r.fail("rooms", "expected two room indices");
    for (int s = 0; s < 2; ++s) {
      w.rooms[s] = wr[s].get<int32_t>();
      if (w.rooms[s] < -1 || w.rooms[s] >= room_count) r.fail("rooms", "room index out of range");
    }
    const Json& doors = r.array("doors");
    for (size_t k = 0; k < doors.size(); ++k) {
      const JsonFields d = r.element(doors[k], indexed("doors", k));
      HouseDoor door{d.flt("offset"), d.flt("width"), d.flt("height")};
      if (d.has("sill")) door.sill = d.flt("sill");
      if (!(door.sill >= 0 && door.sill < door.height)) d.fail("sill", "must be 0..height");
      w.doors.push_back(door);
    }
    if (r.has("colors")) {
      const Json& colors = r.array("colors");
      if (colors.size() != 2) r.fail("colors", "expected two colours (or null)");
      for (size_t s = 0; s < 2; ++s) {
        if (colors[s].is_null()) continue;
        w.colors[s] = colorOf(colors[s]);
        if (!w.colors[s]) r.fail(indexed("colors", s), "expected [r, g, b] 0..1 or null");
      }
    }
    spec.walls.push_back(std::move(w));
  }
  const std::span<const std::string_view> categories = presetCategories(spec.preset);
  const Json& items = root.array("items");
  for (size_t i = 0; i < items.size(); ++i) {
    const JsonFields r = root.element(items[i], indexed("items", i));
    PlacedItem p;
    p.instance = r.i32("instance");
    p.item_id = r.str("item_id");
    p.category = r.str("category");
    if (!p.category.empty()) checkCategory(r, categories, p.category);
    p.role = r.str("role");
    p.room = r.i32("room");
    if (p.room < -1 || p.room >= room_count) r.fail("room", "room index out of range");
    p.position = r.v3("position");
    p.yaw = r.flt("yaw");
    p.size = r.v3("size");
    if (!(p.size.x > 0 && p.size.y > 0 && p.size.z > 0 && p.size.x <= 50 && p.size.y <= 50 &&
          p.size.z <= 50))
      r.fail("size", "each side must be more than 0 and at most 50 m");
    p.support = r.i32("support");
    if (r.has("mirrored")) p.mirrored = r.boolean("mirrored");
    if (r.has("model_rotation")) {
      const std::vector<float> m = r.floats("model_rotation", 9);
      p.model_rotation.emplace();
      std::copy(m.begin(), m.end(), p.model_rotation->begin());
    }
    p.color = readColor(r, "color");
    if (r.has("materials")) {
      const Json& mats = r.array("materials");
      for (size_t k = 0; k < mats.size(); ++k) {
        const JsonFields m = r.element(mats[k], indexed("materials", k));
        p.materials.push_back({m.str("material"), requiredColor(m, "color")});
      }
    }
    spec.items.push_back(std::move(p));
  }
  const Json& subs = root.array("submeshes");
  for (size_t i = 0; i < subs.size(); ++i) {
    const JsonFields r = root.element(subs[i], indexed("submeshes", i));
    SubmeshInstance s;
    s.instance = r.i32("instance");
    s.item_instance = r.i32("item_instance");
    s.category = r.str("category");
    checkCategory(r, categories, s.category);
    s.selector = r.str("selector");
    if (s.selector != "og" && s.selector != "mtl") r.fail("selector", "expected \"og\" or \"mtl\"");
    s.parts = r.strings("parts");
    spec.submeshes.push_back(std::move(s));
  }
  // Instance ids must be exactly 1..N (N the number of instances) so that
  // Scene::instances[id - 1].id == id; bounding them by N first keeps a hostile id from sizing
  // the tables below.
  const size_t n =
      2 * spec.rooms.size() + spec.walls.size() + spec.items.size() + spec.submeshes.size();
  enum class Kind : uint8_t { kUnused, kOther, kItem };
  std::vector<Kind> kinds(n + 1, Kind::kUnused);
  auto claim = [&](int32_t id, Kind kind, const std::string& field) {
    if (id < 1 || static_cast<size_t>(id) > n)
      throw Error(where, "field " + field + ": instance id " + std::to_string(id) +
                             " out of range 1.." + std::to_string(n));
    if (kinds[id] != Kind::kUnused)
      throw Error(where, "field " + field + ": instance id " + std::to_string(id) + " used twice");
    kinds[id] = kind;
  };
  for (size_t i = 0; i < spec.rooms.size(); ++i) {
    claim(spec.rooms[i].floor_instance, Kind::kOther, indexed("rooms", i) + ".floor_instance");
    claim(spec.rooms[i].ceiling_instance, Kind::kOther, indexed("rooms", i) + ".ceiling_instance");
  }
  for (size_t i = 0; i < spec.walls.size(); ++i)
    claim(spec.walls[i].instance, Kind::kOther, indexed("walls", i) + ".instance");
  for (size_t i = 0; i < spec.items.size(); ++i)
    claim(spec.items[i].instance, Kind::kItem, indexed("items", i) + ".instance");
  for (size_t i = 0; i < spec.submeshes.size(); ++i)
    claim(spec.submeshes[i].instance, Kind::kOther, indexed("submeshes", i) + ".instance");
  auto isItem = [&](int32_t id) {
    return id >= 1 && static_cast<size_t>(id) <= n && kinds[id] == Kind::kItem;
  };
  // What an item stands on: the floor (0) or another placed item.
  for (size_t i = 0; i < spec.items.size(); ++i) {
    const int32_t support = spec.items[i].support;
    if (support != 0 && (support == spec.items[i].instance || !isItem(support)))
      throw Error(where, "field " + indexed("items", i) + ".support: no other placed item " +
                             std::to_string(support));
  }
  for (size_t i = 0; i < spec.submeshes.size(); ++i) {
    const int32_t host = spec.submeshes[i].item_instance;
    if (!isItem(host))
      throw Error(where, "field " + indexed("submeshes", i) + ".item_instance: no placed item " +
                             std::to_string(host));
  }
  return spec;
}

void writeHouse(const std::filesystem::path& path, const HouseSpec& spec) {
  // Renamed into place: a rank reading the built-in benchmark never sees half a house.
  writeFileAtomically(path, houseToJson(spec));
}

HouseSpec readHouse(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "cannot open the house file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return houseFromJson(ss.str(), path.string());
}

}  // namespace cow
