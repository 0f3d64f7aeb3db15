#include "scenes/sh3d_import.hpp"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <map>
#include <numbers>
#include <optional>

#include "engine/error.hpp"
#include "engine/log.hpp"
#include "scenes/house_generator.hpp"
#include "scenes/polygon.hpp"
#include "scenes/zip_archive.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

constexpr float kCm = 0.01f;
constexpr float kMaxArcStep = std::numbers::pi_v<float> / 24;  // 7.5 degrees per segment
constexpr float kDoorSillCm = 5;       // an opening starting lower than this reaches the floor
constexpr float kMinOpeningM = 0.01f;  // narrower overlaps of an opening and a wall are not cut
// A door or window stands in a wall whose direction is within this of its width's (cosine);
// round walls turn under a wide window, so theirs is looser.
const float kStraightAlignment = std::cos(15 * std::numbers::pi_v<float> / 180);
const float kArcAlignment = std::cos(35 * std::numbers::pi_v<float> / 180);

Vec3f rgb(uint32_t argb) {
  return {static_cast<float>((argb >> 16) & 255) / 255, static_cast<float>((argb >> 8) & 255) / 255,
          static_cast<float>(argb & 255) / 255};
}
HouseColor rgb(const std::optional<uint32_t>& argb) {
  if (!argb) return std::nullopt;
  return rgb(*argb);
}

float cross(Vec2f a, Vec2f b) { return a.x * b.y - a.y * b.x; }

// The first room whose floor holds `p`, -1 for none.
int32_t roomAt(const std::vector<HouseRoom>& rooms, Vec2f p) {
  for (size_t r = 0; r < rooms.size(); ++r)
    if (pointInPolygon(rooms[r].polygon, p)) return static_cast<int32_t>(r);
  return -1;
}

// A level as imported: the home's own, or one standing for a home without levels.
struct LevelRef {
  std::string id, name;
  float height_cm = 0;
  bool viewable = true;
};

// One straight piece of a home's wall on its way to a HouseWall.
struct Segment {
  Vec2f a, b;  // metres, ends included
  float thickness = 0;
  float height_a = 0, height_b = 0;  // metres
  bool arc = false;                  // part of a round wall
  const Sh3dWall* wall = nullptr;
  struct Opening {
    float s0, s1, sill, top;
  };
  std::vector<Opening> openings;
};

class Importer {
 public:
  Importer(const Sh3dHome& home, const Catalog& catalog, const CategoryTable& table,
           const Sh3dImportOptions& options)
      : home_(home), catalog_(catalog), table_(table), options_(options) {
    for (const Sh3dWall& w : home.walls) walls_by_id_[w.id] = &w;
    for (const CatalogItem& item : catalog.items()) items_by_model_.emplace(item.model, item.id);
  }

  Sh3dImport run();

 private:
  bool navigable(const LevelRef& level) const;
  std::optional<HouseSpec> level(const LevelRef& level, int32_t index);
  void wallSegments(const Sh3dWall& w, std::vector<Segment>& out);
  float joinExtension(const Sh3dWall& w, const std::string& other_id, Vec2f u) const;
  bool cutOpening(const Sh3dPiece& piece, std::vector<Segment>& segments) const;
  bool betweenRooms(const Sh3dPiece& piece, const std::vector<HouseRoom>& rooms) const;
  std::vector<std::string> dropOpenAirRooms(std::vector<HouseRoom>& rooms,
                                            std::vector<std::string>& names,
                                            const std::vector<Segment>& segments) const;
  std::optional<PlacedItem> item(const Sh3dPiece& piece, const std::vector<HouseRoom>& rooms);

  const Sh3dHome& home_;
  const Catalog& catalog_;
  const CategoryTable& table_;
  const Sh3dImportOptions& options_;
  std::map<std::string, const Sh3dWall*> walls_by_id_;
  std::map<std::string, std::string> items_by_model_;  // catalog model path -> item id
  Sh3dImport result_;
};

bool Importer::navigable(const LevelRef& level) const {
  return std::any_of(home_.rooms.begin(), home_.rooms.end(),
                     [&](const Sh3dRoom& r) { return r.level == level.id && r.floor_visible; });
}

// How far a wall's end goes past the point where it meets `other_id`, so that the corner
// between them is closed: half the other wall's thickness over the sine of their angle (none
// for walls nearly in line, at most the other's whole thickness).
float Importer::joinExtension(const Sh3dWall& w, const std::string& other_id, Vec2f u) const {
  if (other_id.empty()) return 0;
  const auto it = walls_by_id_.find(other_id);
  if (it == walls_by_id_.end() || it->second->zeroLength() || it->second->level != w.level)
    return 0;
  const Sh3dWall& other = *it->second;
  const Vec2f d = other.end - other.start;
  const float sine = std::abs(cross(u, d * (1.0f / length(d))));
  if (sine < 0.2f) return 0;
  const float half = other.thickness_cm * kCm / 2;
  return std::min(half / sine, 2 * half);
}

void Importer::wallSegments(const Sh3dWall& w, std::vector<Segment>& out) {
  const Vec2f start = w.start * kCm, end = w.end * kCm;
  const float t = w.thickness_cm * kCm;
  const float h0 = w.height_cm * kCm, h1 = w.height_at_end_cm * kCm;
  std::vector<Vec2f> points{start};
  if (w.arc_extent != 0) {
    // The arc from start to end bulges to the left of the chord (on the plan, y down) for a
    // positive extent; its centre lies on the chord's perpendicular bisector.
    const Vec2f chord = end - start;
    const float len = length(chord);
    const Vec2f left = Vec2f{chord.y, -chord.x} * (1.0f / len);
    const float extent = std::abs(w.arc_extent);
    const float side = w.arc_extent > 0 ? 1.0f : -1.0f;
    const float radius = len / (2 * std::sin(extent / 2));
    const Vec2f centre = (start + end) * 0.5f - left * (side * radius * std::cos(extent / 2));
    const float a0 = std::atan2(start.y - centre.y, start.x - centre.x);
    // Of the two ways round, the one whose middle lies on the bulge's side.
    float sweep = extent;
    const Vec2f mid = centre + Vec2f{std::cos(a0 + sweep / 2), std::sin(a0 + sweep / 2)} * radius;
    if (side * dot(mid - (start + end) * 0.5f, left) < 0) sweep = -extent;
    const int n = std::max(2, static_cast<int>(std::ceil(extent / kMaxArcStep)));
    for (int k = 1; k < n; ++k) {
      const float a = a0 + sweep * static_cast<float>(k) / static_cast<float>(n);
      points.push_back(centre + Vec2f{std::cos(a), std::sin(a)} * radius);
    }
  }
  points.push_back(end);
  const size_t n = points.size() - 1;
  // Between two segments of an arc each reaches a little past the joint, closing the wedge
  // their outer faces would leave.
  const float arc_overlap =
      n > 1 ? t / 2 * std::tan(std::abs(w.arc_extent) / static_cast<float>(n) / 2) : 0;
  for (size_t k = 0; k < n; ++k) {
    Segment s;
    s.a = points[k];
    s.b = points[k + 1];
    const Vec2f u = (s.b - s.a) * (1.0f / length(s.b - s.a));
    const float ext_a = k == 0 ? joinExtension(w, w.wall_at_start, u) : arc_overlap;
    const float ext_b = k + 1 == n ? joinExtension(w, w.wall_at_end, u) : arc_overlap;
    s.a = s.a - u * ext_a;
    s.b = s.b + u * ext_b;
    s.thickness = t;
    s.height_a = h0 + (h1 - h0) * static_cast<float>(k) / static_cast<float>(n);
    s.height_b = h0 + (h1 - h0) * static_cast<float>(k + 1) / static_cast<float>(n);
    s.arc = n > 1;
    s.wall = &w;
    out.push_back(std::move(s));
  }
}

// Marks where a door or window cuts the walls it stands in; false when it stands in none.
bool Importer::cutOpening(const Sh3dPiece& piece, std::vector<Segment>& segments) const {
  const Vec2f centre = piece.position * kCm;
  const Vec2f across = {std::cos(piece.angle), std::sin(piece.angle)};  // the piece's width axis
  const float half_width = piece.width_cm * kCm / 2;
  const float sill = piece.elevation_cm < kDoorSillCm ? 0 : piece.elevation_cm * kCm;
  const float top = (piece.elevation_cm + piece.height_cm) * kCm;
  bool cut = false;
  for (Segment& s : segments) {
    const float len = length(s.b - s.a);
    const Vec2f u = (s.b - s.a) * (1.0f / len);
    if (std::abs(dot(u, across)) < (s.arc ? kArcAlignment : kStraightAlignment)) continue;
    const Vec2f rel = centre - s.a;
    if (std::abs(cross(u, rel)) > s.thickness / 2 + piece.depth_cm * kCm / 2 + 0.02f) continue;
    const float along = dot(rel, u);
    const float s0 = std::max(0.0f, along - half_width), s1 = std::min(len, along + half_width);
    if (s1 - s0 < kMinOpeningM) continue;
    if (sill >= std::min(s.height_a, s.height_b)) continue;  // above the wall
    s.openings.push_back({s0, s1, sill, top});
    cut = true;
  }
  return cut;
}

// Whether a door leads from one room's floor to another's: the points just beyond its two
// faces both lie on floors. A door to the outside is not a way anywhere.
bool Importer::betweenRooms(const Sh3dPiece& piece, const std::vector<HouseRoom>& rooms) const {
  const Vec2f centre = piece.position * kCm;
  const Vec2f normal = {-std::sin(piece.angle), std::cos(piece.angle)};  // the depth axis
  const float reach = piece.depth_cm * kCm / 2 + 0.2f;
  return roomAt(rooms, centre + normal * reach) >= 0 && roomAt(rooms, centre - normal * reach) >= 0;
}

// Leaves out the rooms whose outline is open to the outside: less than 90% of it lies along a
// wall or borders another room. An agent would drive off such a floor's open edge (a garden,
// a balcony with railings) without ever seeing the edge. Repeated until every room left is
// closed, as leaving one out can open its neighbours. Returns the names of those left out.
std::vector<std::string> Importer::dropOpenAirRooms(std::vector<HouseRoom>& rooms,
                                                    std::vector<std::string>& names,
                                                    const std::vector<Segment>& segments) const {
  constexpr float kStep = 0.1f;     // metres between samples of an outline
  constexpr float kMargin = 0.05f;  // how far off a wall's face a sample still lies along it
  constexpr float kClosed = 0.9f;
  const auto along_wall = [&](Vec2f p) {
    for (const Segment& s : segments) {
      const Vec2f d = s.b - s.a;
      const float t = std::clamp(dot(p - s.a, d) / dot(d, d), 0.0f, 1.0f);
      if (length(p - (s.a + d * t)) <= s.thickness / 2 + kMargin) return true;
    }
    return false;
  };
  std::vector<std::string> dropped;
  for (bool changed = true; changed;) {
    changed = false;
    for (size_t r = 0; r < rooms.size(); ++r) {
      const std::vector<Vec2f>& poly = rooms[r].polygon;
      int samples = 0, closed = 0;
      for (size_t i = 0; i < poly.size(); ++i) {
        const Vec2f a = poly[i], b = poly[(i + 1) % poly.size()];
        const float len = length(b - a);
        const Vec2f u = (b - a) * (1.0f / len), n = {-u.y, u.x};
        for (float t = kStep / 2; t < len; t += kStep) {
          const Vec2f p = a + u * t;
          ++samples;
          if (along_wall(p)) {
            ++closed;
            continue;
          }
          // The side of the edge away from this room: is it another room's floor?
          const Vec2f out = pointInPolygon(poly, p + n * kStep) ? p - n * kStep : p + n * kStep;
          for (size_t o = 0; o < rooms.size(); ++o)
            if (o != r && pointInPolygon(rooms[o].polygon, out)) {
              ++closed;
              break;
            }
        }
      }
      if (samples == 0 || static_cast<float>(closed) >= kClosed * static_cast<float>(samples))
        continue;
      dropped.push_back(names[r]);
      rooms.erase(rooms.begin() + static_cast<std::ptrdiff_t>(r));
      names.erase(names.begin() + static_cast<std::ptrdiff_t>(r));
      changed = true;
      break;
    }
  }
  return dropped;
}

std::optional<PlacedItem> Importer::item(const Sh3dPiece& piece,
                                         const std::vector<HouseRoom>& rooms) {
  const CatalogItem* ci = piece.catalog_id.empty() ? nullptr : catalog_.find(piece.catalog_id);
  if (ci == nullptr) {
    std::string model = piece.model;
    while (!model.empty() && model.front() == '/') model.erase(0, 1);
    if (const auto it = items_by_model_.find(model); it != items_by_model_.end())
      ci = catalog_.find(it->second);
  }
  if (ci == nullptr) {
    result_.unknown.push_back(piece.name +
                              (piece.catalog_id.empty() ? "" : " (" + piece.catalog_id + ")"));
    return std::nullopt;
  }
  PlacedItem p;
  p.item_id = ci->id;
  p.category = std::string(table_.categoryOf(options_.preset, ci->id));
  p.role = "sh3d";
  const Vec2f centre = piece.position * kCm;
  p.room = roomAt(rooms, centre);
  p.position = {centre.x, piece.elevation_cm * kCm, centre.y};
  p.yaw = std::remainder(-piece.angle, 2 * std::numbers::pi_v<float>);
  p.size = Vec3f{piece.width_cm, piece.height_cm, piece.depth_cm} * kCm;
  p.mirrored = piece.model_mirrored;
  // The catalogue's model is already turned by its item's rotation C; the piece wants its own,
  // P: P * C^T turns the one into the other.
  const std::array<float, 9>& pr = piece.model_rotation;
  const std::array<float, 9>& cr = ci->model_rotation;
  std::array<float, 9> m{};
  bool identity = true;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      float v = 0;
      for (int k = 0; k < 3; ++k) v += pr[i * 3 + k] * cr[j * 3 + k];
      m[i * 3 + j] = v;
      identity &= std::abs(v - (i == j ? 1.0f : 0.0f)) < 1e-4f;
    }
  if (!identity) p.model_rotation = m;
  p.color = rgb(piece.color);
  for (const Sh3dMaterial& mat : piece.materials) {
    if (mat.color) p.materials.push_back({mat.name, rgb(*mat.color)});
    if (!mat.texture.empty()) ++result_.counts.texture_overrides;
  }
  return p;
}

std::optional<HouseSpec> Importer::level(const LevelRef& level, int32_t index) {
  HouseSpec spec;
  spec.preset = options_.preset;
  spec.split = options_.split;
  spec.index = index;
  spec.source = options_.source + (level.name.empty() ? "" : ", level '" + level.name + "'");
  spec.ceiling_height = std::clamp(level.height_cm * kCm, 2.0f, 20.0f);

  // Rooms and walls first: a level whose every room is open to the outside is no house, and
  // then all of it counts as left out with the level.
  int32_t floorless = 0, walls = 0, joints = 0;
  std::vector<std::string> room_names;  // as the home names them, for messages
  for (const Sh3dRoom& r : home_.rooms) {
    if (r.level != level.id) continue;
    HouseRoom room;
    room.type = sh3dRoomType(r.name);
    for (Vec2f p : r.points) {
      const Vec2f q = p * kCm;
      if (room.polygon.empty() || length(q - room.polygon.back()) > 1e-4f)
        room.polygon.push_back(q);
    }
    while (room.polygon.size() > 1 && length(room.polygon.front() - room.polygon.back()) <= 1e-4f)
      room.polygon.pop_back();
    const float area2 = room.polygon.size() >= 3 ? signedArea2(room.polygon) : 0;
    if (!r.floor_visible || std::abs(area2) < 1e-4f) {
      ++floorless;
      continue;
    }
    if (area2 > 0) std::reverse(room.polygon.begin(), room.polygon.end());
    room.floor_color = rgb(r.floor_color);
    room.ceiling_color = rgb(r.ceiling_color);
    spec.rooms.push_back(std::move(room));
    room_names.push_back(r.name.empty() ? "(unnamed)" : "'" + r.name + "'");
  }

  std::vector<Segment> segments;
  for (const Sh3dWall& w : home_.walls) {
    if (w.level != level.id) continue;
    if (w.zeroLength()) {
      ++joints;
      continue;
    }
    wallSegments(w, segments);
    ++walls;
  }

  const std::vector<std::string> open_air = dropOpenAirRooms(spec.rooms, room_names, segments);
  if (spec.rooms.empty()) return std::nullopt;
  Sh3dImportCounts& counts = result_.counts;
  counts.rooms += static_cast<int32_t>(spec.rooms.size());
  counts.floorless_rooms += floorless;
  counts.open_air_rooms += static_cast<int32_t>(open_air.size());
  counts.walls += walls;
  counts.wall_joints += joints;
  result_.open_air.insert(result_.open_air.end(), open_air.begin(), open_air.end());

  for (const Sh3dPiece& piece : home_.pieces) {
    if (piece.level != level.id) continue;
    if (!piece.visible) {
      ++counts.hidden;
      continue;
    }
    if (piece.pitch != 0 || piece.roll != 0) {
      ++counts.tilted;
      continue;
    }
    const bool opening = piece.kind == Sh3dPiece::Kind::kDoorOrWindow;
    const bool door = opening && piece.elevation_cm < kDoorSillCm;
    const bool in_wall = opening && cutOpening(piece, segments);
    const bool doorway = in_wall && door && betweenRooms(piece, spec.rooms);
    if (doorway) {
      ++counts.doors;
      continue;
    }
    std::optional<PlacedItem> p = item(piece, spec.rooms);
    if (in_wall && door)
      ++counts.closed_doors;
    else if (in_wall)
      ++counts.windows;
    else if (p)
      ++counts.furniture;
    else
      ++counts.unknown;
    if (opening && !in_wall && p) ++counts.openings_in_no_wall;
    if (!p) continue;
    spec.items.push_back(std::move(*p));
  }

  for (Segment& s : segments) {
    HouseWall w;
    w.a = s.a;
    w.b = s.b;
    w.thickness = s.thickness;
    w.height = s.height_a;
    if (s.height_b != s.height_a) w.height_b = s.height_b;
    // The house's rooms[0] side is the plan's right of the way from a to b.
    w.colors = {rgb(s.wall->right_color), rgb(s.wall->left_color)};
    const float len = length(s.b - s.a);
    const Vec2f u = (s.b - s.a) * (1.0f / len);
    const Vec2f n = {-u.y, u.x};
    for (int side = 0; side < 2; ++side) {
      // The room most of three points just off this face lie in.
      std::map<int32_t, int> votes;
      for (float f : {0.25f, 0.5f, 0.75f}) {
        const Vec2f p =
            s.a + u * (f * len) + n * ((side == 0 ? 1.0f : -1.0f) * (s.thickness / 2 + 0.05f));
        if (const int32_t room = roomAt(spec.rooms, p); room >= 0) ++votes[room];
      }
      int best = 0;
      for (const auto& [room, v] : votes)
        if (v > best) {
          best = v;
          w.rooms[side] = room;
        }
    }
    // Openings overlapping along the wall become one.
    std::sort(s.openings.begin(), s.openings.end(),
              [](const Segment::Opening& x, const Segment::Opening& y) { return x.s0 < y.s0; });
    std::vector<Segment::Opening> merged;
    for (const Segment::Opening& o : s.openings) {
      if (!merged.empty() && o.s0 <= merged.back().s1 + 1e-3f) {
        Segment::Opening& m = merged.back();
        m.s1 = std::max(m.s1, o.s1);
        m.sill = std::min(m.sill, o.sill);
        m.top = std::max(m.top, o.top);
      } else {
        merged.push_back(o);
      }
    }
    for (const Segment::Opening& o : merged)
      w.doors.push_back({(o.s0 + o.s1) / 2, o.s1 - o.s0, o.top, o.sill});
    spec.walls.push_back(std::move(w));
    ++counts.wall_segments;
  }

  // Instance ids as the generator numbers them: rooms' floors and ceilings, walls, items, parts.
  int32_t next = 1;
  for (HouseRoom& r : spec.rooms) {
    r.floor_instance = next++;
    r.ceiling_instance = next++;
  }
  for (HouseWall& w : spec.walls) w.instance = next++;
  for (PlacedItem& p : spec.items) p.instance = next++;
  // What a piece stands on: the highest other piece whose top is at its elevation (within
  // 3 cm) and whose footprint holds its centre.
  for (size_t i = 0; i < spec.items.size(); ++i) {
    PlacedItem& p = spec.items[i];
    if (p.position.y < 0.01f) continue;
    float best = -1;
    for (size_t j = 0; j < spec.items.size(); ++j) {
      const PlacedItem& q = spec.items[j];
      const float q_top = q.position.y + q.size.y;
      if (j == i || std::abs(q_top - p.position.y) > 0.03f || q_top <= best) continue;
      const Vec2f rel = {p.position.x - q.position.x, p.position.z - q.position.z};
      const float c = std::cos(q.yaw), s = std::sin(q.yaw);
      // Into q's own frame: undo its yaw (x' = c x + s z, z' = -s x + c z).
      const float lx = c * rel.x - s * rel.y, lz = s * rel.x + c * rel.y;
      if (std::abs(lx) > q.size.x / 2 || std::abs(lz) > q.size.z / 2) continue;
      best = q_top;
      p.support = q.instance;
    }
  }
  addSubmeshInstances(table_, spec, next);
  // As its file will say (lengths to 0.1 mm, colours to 1e-4): the spec equals the spec read back.
  return houseFromJson(houseToJson(spec), spec.source);
}

Sh3dImport Importer::run() {
  presetSet(options_.preset);  // throws for an unknown preset
  houseSeed(options_.split, options_.first_index);
  std::vector<LevelRef> levels;
  if (home_.levels.empty()) {
    levels.push_back({"", "", home_.wall_height_cm, true});
  } else {
    std::vector<const Sh3dLevel*> order;
    for (const Sh3dLevel& l : home_.levels) order.push_back(&l);
    std::stable_sort(order.begin(), order.end(), [](const Sh3dLevel* a, const Sh3dLevel* b) {
      return a->elevation_cm != b->elevation_cm ? a->elevation_cm < b->elevation_cm
                                                : a->elevation_index < b->elevation_index;
    });
    for (const Sh3dLevel* l : order) levels.push_back({l->id, l->name, l->height_cm, l->viewable});
  }
  for (const LevelRef& level : levels) {
    const std::string label = level.name.empty() ? "the home" : "level '" + level.name + "'";
    std::string why = !level.viewable ? "hidden" : !navigable(level) ? "no room with a floor" : "";
    if (why.empty()) {
      const int32_t index = options_.first_index + static_cast<int32_t>(result_.houses.size());
      std::optional<HouseSpec> house = this->level(level, index);
      if (house) {
        result_.houses.push_back(std::move(*house));
        result_.levels.push_back(level.name);
        continue;
      }
      why = "every room is open to the outside";
    }
    result_.skipped.push_back(label + ": " + why);
    for (const Sh3dWall& w : home_.walls) result_.counts.other_level_walls += w.level == level.id;
    for (const Sh3dRoom& r : home_.rooms) result_.counts.other_level_rooms += r.level == level.id;
    for (const Sh3dPiece& p : home_.pieces)
      result_.counts.other_level_pieces += p.level == level.id;
  }
  if (result_.houses.empty())
    throw Error(options_.source,
                "no level of the home has a room with a visible floor inside its walls");
  std::sort(result_.unknown.begin(), result_.unknown.end());
  return std::move(result_);
}

}  // namespace

Sh3dImport importSh3dHome(const Sh3dHome& home, const Catalog& catalog, const CategoryTable& table,
                          const Sh3dImportOptions& options) {
  return Importer(home, catalog, table, options).run();
}

std::string sh3dRoomType(const std::string& name) {
  std::string s;
  for (char c : name) s += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto has = [&](std::initializer_list<const char*> words) {
    return std::any_of(words.begin(), words.end(),
                       [&](const char* w) { return s.find(w) != std::string::npos; });
  };
  // Earlier rows win: "Dining room and kitchen" is a kitchen, "Living room" not a "room".
  if (has({"kitchen"})) return "kitchen";
  if (has({"living", "lounge", "salon"})) return "living";
  if (has({"dining"})) return "dining";
  if (has({"bath", "wc", "toilet", "shower"})) return "bathroom";
  if (has({"bed", "nursery"})) return "bedroom";  // "bed" also takes the examples' "Bedrom #3"
  if (has({"office", "study"})) return "office";
  if (has({"hall", "corridor", "entrance", "landing", "lobby"})) return "hallway";
  if (has({"garage"})) return "garage";
  if (has({"terrace", "balcony", "exterior", "garden", "patio", "porch"})) return "outdoor";
  return "room";
}

std::vector<fs::path> writeImportedHouses(const Sh3dImport& imported, const std::string& stem,
                                          const fs::path& dir) {
  std::vector<fs::path> files;
  for (size_t k = 0; k < imported.houses.size(); ++k) {
    files.push_back(dir / (imported.houses.size() == 1 ? stem + ".json"
                                                       : stem + "_" + std::to_string(k) + ".json"));
    writeHouse(files.back(), imported.houses[k]);
  }
  return files;
}

std::string describeImport(const Sh3dImport& imported) {
  const Sh3dImportCounts& c = imported.counts;
  const auto n = [](int32_t k, const char* one, const char* many) {
    return std::to_string(k) + " " + (k == 1 ? one : many);
  };
  std::string text = n(c.rooms, "room", "rooms") + ", " + n(c.walls, "wall", "walls") + " (" +
                     n(c.wall_segments, "straight piece", "straight pieces") + "), " +
                     n(c.doors, "doorway", "doorways") + " and " +
                     n(c.windows, "window", "windows") + " cut, " +
                     n(c.furniture, "piece", "pieces") + " placed";
  const auto add = [&](int32_t k, const char* one, const char* many) {
    if (k > 0) text += ", " + n(k, one, many);
  };
  add(c.closed_doors, "door to the outside (closed)", "doors to the outside (closed)");
  add(c.unknown, "unknown piece", "unknown pieces");
  add(c.hidden, "hidden piece", "hidden pieces");
  add(c.tilted, "tilted piece left out", "tilted pieces left out");
  add(c.floorless_rooms, "room without a floor", "rooms without a floor");
  add(c.wall_joints, "wall joint", "wall joints");
  add(c.openings_in_no_wall, "door or window in no wall (placed as furniture)",
      "doors or windows in no wall (placed as furniture)");
  add(c.texture_overrides, "material texture kept as the model's",
      "material textures kept as the model's");
  if (!imported.open_air.empty()) {
    text += ", open-air rooms left out:";
    for (const std::string& name : imported.open_air) text += " " + name;
  }
  for (const std::string& level : imported.skipped) text += "; skipped " + level;
  return text;
}

std::string unknownPiecesWarning(const Sh3dImport& imported) {
  if (imported.unknown.empty()) return "";
  std::string text = std::to_string(imported.unknown.size()) +
                     (imported.unknown.size() == 1 ? " piece" : " pieces") +
                     " not in the catalogue, left out: ";
  for (size_t i = 0; i < imported.unknown.size(); ++i)
    text += (i == 0 ? "" : ", ") + imported.unknown[i];
  return text;
}

std::vector<ImportedHome> writeSh3dExampleHouses(const Catalog& catalog, const CategoryTable& table,
                                                 const fs::path& jar, const fs::path& dir) {
  const ZipArchive zip(jar);
  std::vector<ImportedHome> homes;
  int32_t next = 0;
  for (const std::string& member : sh3dExampleHomes(jar)) {
    const auto t0 = std::chrono::steady_clock::now();
    ImportedHome home;
    home.name = fs::path(member).stem().string();
    const std::string where = jar.string() + ":" + member;
    const std::optional<std::string> xml = zip.read(member);
    if (!xml) throw Error(where, "cannot be read from the jar");
    Sh3dImportOptions options;
    options.preset = std::string(kSh3dExamplesPreset);
    options.split = "val";
    options.first_index = next;
    options.source = home.name + ".xml";
    home.imported = importSh3dHome(parseSh3dHome(*xml, where), catalog, table, options);
    home.files = writeImportedHouses(home.imported, home.name, dir);
    next += static_cast<int32_t>(home.imported.houses.size());
    home.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    homes.push_back(std::move(home));
  }
  return homes;
}

}  // namespace cow
