#include "scenes/sh3d_home.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include <pugixml.hpp>

#include "engine/error.hpp"
#include "scenes/zip_archive.hpp"

namespace cow {
namespace {

constexpr std::string_view kExamplesFolder = "com/eteks/sweethome3d/io/resources/examples/";

// One element of the document, for its errors: "wall 'wall3'", "room 'Kitchen'",
// "pieceOfFurniture 'Armchair' (#12)" (the ordinal among its kind, 1-based, when it has no id).
class Element {
 public:
  Element(pugi::xml_node node, const std::string& where, int32_t ordinal)
      : node_(node), where_(where) {
    name_ = node.name();
    const char* id = node.attribute("id").as_string(nullptr);
    const char* label = node.attribute("name").as_string(nullptr);
    if (id != nullptr)
      name_ += " '" + std::string(id) + "'";
    else if (label != nullptr)
      name_ += " '" + std::string(label) + "' (#" + std::to_string(ordinal) + ")";
    else
      name_ += " #" + std::to_string(ordinal);
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw Error(where_, name_ + ": " + what);
  }

  bool has(const char* key) const { return !node_.attribute(key).empty(); }
  std::string text(const char* key) const { return node_.attribute(key).as_string(); }

  // A finite number; `fallback` when the attribute is absent, an error when it is required.
  float number(const char* key, std::optional<float> fallback = std::nullopt) const {
    const pugi::xml_attribute a = node_.attribute(key);
    if (a.empty()) {
      if (!fallback) fail(std::string("missing ") + key);
      return *fallback;
    }
    const std::string_view s = a.as_string();
    float v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v))
      fail(std::string(key) + " '" + std::string(s) + "' is not a finite number");
    return v;
  }

  int32_t integer(const char* key, int32_t fallback) const {
    const pugi::xml_attribute a = node_.attribute(key);
    if (a.empty()) return fallback;
    const std::string_view s = a.as_string();
    int32_t v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size())
      fail(std::string(key) + " '" + std::string(s) + "' is not an integer");
    return v;
  }

  float positive(const char* key) const {
    const float v = number(key);
    if (!(v > 0)) fail(std::string(key) + " must be positive, got " + text(key));
    return v;
  }

  bool flag(const char* key, bool fallback) const {
    const pugi::xml_attribute a = node_.attribute(key);
    if (a.empty()) return fallback;
    const std::string_view s = a.as_string();
    if (s != "true" && s != "false") fail(std::string(key) + " must be true or false");
    return s == "true";
  }

  // An ARGB colour written as 8 hexadecimal digits.
  std::optional<uint32_t> color(const char* key) const {
    const pugi::xml_attribute a = node_.attribute(key);
    if (a.empty()) return std::nullopt;
    const std::string_view s = a.as_string();
    uint32_t v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 16);
    if (s.size() != 8 || ec != std::errc() || end != s.data() + s.size())
      fail(std::string(key) + " '" + std::string(s) + "' is not an ARGB colour");
    return v;
  }

 private:
  pugi::xml_node node_;
  const std::string& where_;
  std::string name_;
};

struct Reader {
  const std::string& where;
  Sh3dHome home;
  int32_t walls = 0, rooms = 0, pieces = 0, levels = 0;

  // An element's level: one of the home's (read first), or none in a home without levels.
  void checkLevel(const Element& e, const std::string& level) const {
    const bool known = level.empty()
                           ? home.levels.empty()
                           : std::any_of(home.levels.begin(), home.levels.end(),
                                         [&](const Sh3dLevel& l) { return l.id == level; });
    if (!known) e.fail("unknown level '" + level + "'");
  }

  void level(pugi::xml_node node) {
    const Element e(node, where, ++levels);
    Sh3dLevel l;
    l.id = e.text("id");
    if (l.id.empty()) e.fail("missing id");
    l.name = e.text("name");
    l.elevation_cm = e.number("elevation", 0.0f);
    l.height_cm = e.number("height", home.wall_height_cm);
    l.floor_thickness_cm = e.number("floorThickness", 0.0f);
    l.elevation_index = e.integer("elevationIndex", 0);
    // Older homes (the examples) write "visible".
    l.viewable = e.flag("viewable", e.flag("visible", true));
    home.levels.push_back(std::move(l));
  }

  void wall(pugi::xml_node node) {
    const Element e(node, where, ++walls);
    Sh3dWall w;
    w.id = e.text("id");
    w.level = e.text("level");
    checkLevel(e, w.level);
    w.start = {e.number("xStart"), e.number("yStart")};
    w.end = {e.number("xEnd"), e.number("yEnd")};
    w.wall_at_start = e.text("wallAtStart");
    w.wall_at_end = e.text("wallAtEnd");
    if (w.zeroLength() && (w.wall_at_start.empty() || w.wall_at_end.empty()))
      e.fail("zero length (and not a joint between two walls)");
    w.thickness_cm = e.positive("thickness");
    w.height_cm = e.number("height", home.wall_height_cm);
    w.height_at_end_cm = e.number("heightAtEnd", w.height_cm);
    w.arc_extent = e.number("arcExtent", 0.0f);
    w.left_color = e.color("leftSideColor");
    w.right_color = e.color("rightSideColor");
    home.walls.push_back(std::move(w));
  }

  void room(pugi::xml_node node) {
    const Element e(node, where, ++rooms);
    Sh3dRoom r;
    r.level = e.text("level");
    checkLevel(e, r.level);
    r.name = e.text("name");
    r.floor_visible = e.flag("floorVisible", true);
    r.ceiling_visible = e.flag("ceilingVisible", true);
    r.floor_color = e.color("floorColor");
    r.ceiling_color = e.color("ceilingColor");
    int32_t ordinal = 0;
    for (pugi::xml_node p : node.children("point")) {
      const Element point(p, where, ++ordinal);
      r.points.push_back({point.number("x"), point.number("y")});
    }
    if (r.points.size() < 3)
      e.fail("fewer than 3 points (" + std::to_string(r.points.size()) + ")");
    home.rooms.push_back(std::move(r));
  }

  void piece(pugi::xml_node node, Sh3dPiece::Kind kind, const std::string& level,
             const std::string& group) {
    const Element e(node, where, ++pieces);
    Sh3dPiece p;
    p.kind = kind;
    p.level = e.has("level") ? e.text("level") : level;
    checkLevel(e, p.level);
    p.catalog_id = e.text("catalogId");
    p.name = e.text("name");
    p.model = e.text("model");
    if (p.model.empty()) e.fail("missing model");
    p.group = group;
    p.position = {e.number("x"), e.number("y")};
    p.elevation_cm = e.number("elevation", 0.0f);
    p.angle = e.number("angle", 0.0f);
    p.pitch = e.number("pitch", 0.0f);
    p.roll = e.number("roll", 0.0f);
    p.width_cm = e.positive("width");
    p.depth_cm = e.positive("depth");
    p.height_cm = e.positive("height");
    p.model_mirrored = e.flag("modelMirrored", false);
    p.visible = e.flag("visible", true);
    if (e.has("modelRotation")) {
      std::istringstream in(e.text("modelRotation"));
      for (float& v : p.model_rotation)
        if (!(in >> v) || !std::isfinite(v)) e.fail("modelRotation must be 9 numbers");
      std::string rest;
      if (in >> rest) e.fail("modelRotation must be 9 numbers");
    }
    p.color = e.color("color");
    int32_t ordinal = 0;
    for (pugi::xml_node m : node.children("material")) {
      const Element material(m, where, ++ordinal);
      Sh3dMaterial out;
      out.name = material.text("name");
      out.color = material.color("color");
      const pugi::xml_node texture = m.child("texture");
      if (texture) out.texture = texture.attribute("image").as_string();
      p.materials.push_back(std::move(out));
    }
    home.pieces.push_back(std::move(p));
  }

  // The furniture of `parent` (the home or a group), groups walked into.
  void furniture(pugi::xml_node parent, const std::string& level, const std::string& group) {
    for (pugi::xml_node node : parent.children()) {
      const std::string_view tag = node.name();
      if (tag == "pieceOfFurniture") {
        piece(node, Sh3dPiece::Kind::kFurniture, level, group);
      } else if (tag == "light") {
        piece(node, Sh3dPiece::Kind::kLight, level, group);
      } else if (tag == "doorOrWindow") {
        piece(node, Sh3dPiece::Kind::kDoorOrWindow, level, group);
      } else if (tag == "furnitureGroup") {
        ++home.groups;
        const std::string name = node.attribute("name").as_string();
        const std::string inner_level =
            node.attribute("level").empty() ? level : node.attribute("level").as_string();
        furniture(node, inner_level, group.empty() ? name : group + "/" + name);
      }
    }
  }
};

}  // namespace

Sh3dHome parseSh3dHome(std::string_view xml, const std::string& where) {
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed = doc.load_buffer(xml.data(), xml.size());
  if (!parsed)
    throw Error(where, std::string("not XML: ") + parsed.description() + " at byte " +
                           std::to_string(parsed.offset));
  const pugi::xml_node root = doc.document_element();
  if (std::string_view(root.name()) != "home")
    throw Error(where, std::string("not a Sweet Home 3D home (the root element is <") +
                           root.name() + ">, not <home>)");
  Reader reader{where, {}};
  Sh3dHome& home = reader.home;
  const Element top(root, where, 1);
  home.name = top.text("name");
  home.wall_height_cm = top.number("wallHeight", 250.0f);
  for (pugi::xml_node node : root.children("level")) reader.level(node);
  for (pugi::xml_node node : root.children("wall")) reader.wall(node);
  for (pugi::xml_node node : root.children("room")) reader.room(node);
  reader.furniture(root, "", "");
  return home;
}

Sh3dHome readSh3dHome(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "file not found");
  char magic[2] = {};
  in.read(magic, 2);
  if (magic[0] == 'P' && magic[1] == 'K') {  // a zip: a .sh3d
    const ZipArchive zip(path);
    const std::optional<std::string> xml = zip.read("Home.xml");
    if (!xml)
      throw Error(path.string(),
                  "holds no Home.xml (a home saved by Sweet Home 3D before 5.3 is not read)");
    return parseSh3dHome(*xml, path.string() + ":Home.xml");
  }
  in.seekg(0);
  std::ostringstream text;
  text << in.rdbuf();
  return parseSh3dHome(text.str(), path.string());
}

std::vector<std::string> sh3dExampleHomes(const std::filesystem::path& jar) {
  const ZipArchive zip(jar);
  std::vector<std::string> homes;
  for (const std::string& name : zip.names())
    if (name.starts_with(kExamplesFolder) && name.ends_with(".xml") &&
        name.find('/', kExamplesFolder.size()) == std::string::npos)
      homes.push_back(name);
  std::sort(homes.begin(), homes.end());
  return homes;
}

}  // namespace cow
