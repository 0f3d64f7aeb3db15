#include "scenes/house_generator.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"

namespace cow {
namespace {

// The generator's draws on the engine's xoshiro256** stream: integer arithmetic only feeds them,
// so every platform gives the same house.
class HouseRng {
 public:
  explicit HouseRng(uint64_t seed) : rng_(seed) {}
  float uniform() { return rng_.uniformFloat(); }  // [0, 1)
  float uniform(float lo, float hi) { return lo + (hi - lo) * uniform(); }
  int32_t below(int32_t n) { return n <= 1 ? 0 : static_cast<int32_t>((rng_.next() >> 33) % n); }
  int32_t range(int32_t lo, int32_t hi) { return lo + below(hi - lo + 1); }  // inclusive
  bool chance(float p) { return uniform() < p; }
  template <class T>
  void shuffle(std::vector<T>& v) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[below(static_cast<int32_t>(i))]);
  }

 private:
  Rng rng_;
};

// Spec values are stored rounded to what the JSON keeps, so a written spec reads back equal.
float q(float v) { return static_cast<float>(std::round(static_cast<double>(v) * 1e4) / 1e4); }
float qYaw(float v) { return static_cast<float>(std::round(static_cast<double>(v) * 1e6) / 1e6); }
float snap(float v, float step) { return std::round(v / step) * step; }

// Axis-aligned rectangle in (x, z), x0 < x1 and z0 < z1.
struct Rect {
  float x0 = 0, z0 = 0, x1 = 0, z1 = 0;
  float w() const { return x1 - x0; }
  float d() const { return z1 - z0; }
  float area() const { return w() * d(); }
  Rect shrunk(float m) const { return {x0 + m, z0 + m, x1 - m, z1 - m}; }
  bool overlaps(const Rect& o, float margin = 0) const {
    return x0 < o.x1 + margin && o.x0 < x1 + margin && z0 < o.z1 + margin && o.z0 < z1 + margin;
  }
  bool contains(const Rect& o) const {
    return o.x0 >= x0 && o.x1 <= x1 && o.z0 >= z0 && o.z1 <= z1;
  }
};

float distanceToRect(float x, float z, const Rect& r) {
  const float dx = std::max({r.x0 - x, 0.0f, x - r.x1});
  const float dz = std::max({r.z0 - z, 0.0f, z - r.z1});
  return std::sqrt(dx * dx + dz * dz);
}

constexpr float kWallThickness = 0.1f;
constexpr float kHalfWall = kWallThickness / 2;
constexpr float kDoorWidth = 0.9f;
constexpr float kDoorHeight = 2.0f;
constexpr float kMinRoomSide = 2.2f;  // two rooms across any split then share >= 1.1 m of wall
constexpr float kMinDoorWall = 1.1f;  // a door and half a wall on either side
constexpr float kAgentRadius = 0.18f;
constexpr float kClearance = kAgentRadius + 0.02f;
constexpr float kApproach = 0.6f;  // an object counts as reachable from within this of it
constexpr float kCell = 0.1f;
constexpr float kWallGap = 0.01f;  // between an item's back and the wall

// Where a role goes. Sides of a room: 0 = low z wall (items face +z), 1 = high x, 2 = high z,
// 3 = low x; yaw = kSideYaw[side] turns the model's +Z front into the room.
enum class Placement { kWall, kCorner, kCentre, kSurface, kWallMounted, kNone };
constexpr float kSideYaw[4] = {0.0f, -kPi / 2, kPi, kPi / 2};

struct RoleInfo {
  std::string_view role;
  Placement placement;
  float elevation;  // default bottom height for wall-mounted items without a catalog elevation
  std::string_view rooms;  // preferred room types, best first, for the coverage pass
};

constexpr RoleInfo kRoleInfo[] = {
    {"appliance", Placement::kWall, 0, "kitchen"},
    {"armchair", Placement::kWall, 0, "living office bedroom"},
    {"bath_mat", Placement::kCentre, 0, "bathroom"},
    {"bath_sink", Placement::kWall, 0, "bathroom"},
    {"bathtub", Placement::kWall, 0, "bathroom"},
    {"bed", Placement::kWall, 0, "bedroom"},
    {"bench", Placement::kWall, 0, "hallway bedroom living gym dining"},
    {"bookcase", Placement::kWall, 0, "living office bedroom hallway"},
    {"clothes_rack", Placement::kWall, 0, "bedroom hallway"},
    {"coffee_table", Placement::kCentre, 0, "living"},
    {"counter", Placement::kWall, 0, "kitchen"},
    {"cupboard", Placement::kWall, 0, "dining living kitchen hallway"},
    {"decor", Placement::kSurface, 0, "living office bedroom"},
    {"desk", Placement::kWall, 0, "office bedroom"},
    {"dining_chair", Placement::kWall, 0, "dining kitchen bedroom"},
    {"dining_table", Placement::kCentre, 0, "dining kitchen"},
    {"dresser", Placement::kWall, 0, "bedroom"},
    {"filing_cabinet", Placement::kWall, 0, "office"},
    {"fireplace", Placement::kWall, 0, "living dining"},
    {"floor_lamp", Placement::kCorner, 0, "living bedroom office"},
    {"floor_object", Placement::kWall, 0, "bedroom office living hallway gym"},
    {"floor_plant", Placement::kCorner, 0, "living hallway office dining bedroom"},
    {"folded_clothes", Placement::kSurface, 0, "bedroom"},
    {"fridge", Placement::kWall, 0, "kitchen"},
    {"garbage_can", Placement::kCorner, 0, "kitchen office bathroom"},
    {"gym", Placement::kWall, 0, "gym office bedroom living"},
    {"island", Placement::kCentre, 0, "kitchen"},
    {"kitchen_sink", Placement::kWall, 0, "kitchen"},
    {"kitchen_tall", Placement::kWall, 0, "kitchen"},
    {"kitchen_upper", Placement::kWallMounted, 1.45f, "kitchen"},
    {"microwave", Placement::kSurface, 0, "kitchen"},
    {"monitor", Placement::kSurface, 0, "office bedroom"},
    {"nightstand", Placement::kWall, 0, "bedroom"},
    {"office_chair", Placement::kWall, 0, "office"},
    {"photo_frame", Placement::kSurface, 0, "living bedroom office dining"},
    {"piano", Placement::kWall, 0, "living"},
    {"pouf", Placement::kCentre, 0, "living bedroom"},
    {"radiator", Placement::kWall, 0, "living bedroom office dining"},
    {"rug", Placement::kCentre, 0, "living bedroom"},
    {"shelves", Placement::kWall, 0, "living office bedroom"},
    {"shower", Placement::kCorner, 0, "bathroom"},
    {"small_plant", Placement::kSurface, 0, "living office dining bedroom kitchen"},
    {"sofa", Placement::kWall, 0, "living"},
    {"stool", Placement::kWall, 0, "kitchen bathroom bedroom"},
    {"surface_object", Placement::kSurface, 0, "living kitchen dining office bedroom"},
    {"table_lamp", Placement::kSurface, 0, "bedroom living office"},
    {"toilet", Placement::kWall, 0, "bathroom"},
    {"towel", Placement::kWallMounted, 0.9f, "bathroom kitchen"},
    {"towel_surface", Placement::kSurface, 0, "bathroom"},
    {"tv", Placement::kSurface, 0, "living bedroom office"},
    {"tv_stand", Placement::kWall, 0, "living bedroom"},
    {"tv_unit", Placement::kWall, 0, "living bedroom"},
    {"wall_picture", Placement::kWallMounted, 1.45f, "living bedroom dining hallway office"},
    {"wall_tv", Placement::kWallMounted, 1.05f, "living bedroom gym"},
    {"wardrobe", Placement::kWall, 0, "bedroom hallway"},
};

const RoleInfo* roleInfo(std::string_view role) {
  for (const RoleInfo& r : kRoleInfo)
    if (r.role == role) return &r;
  return nullptr;
}

// Roles whose top is a surface small objects stand on.
bool isSupportRole(std::string_view role) {
  static constexpr std::string_view kSupports[] = {
      "dining_table", "coffee_table", "desk",    "counter",  "island",        "dresser",
      "nightstand",   "tv_stand",     "shelves", "cupboard", "filing_cabinet"};
  return std::find(std::begin(kSupports), std::end(kSupports), role) != std::end(kSupports);
}

// Tile textures per room type, best first; ids of sweethome3d.jar's default texture catalog.
struct Palette {
  std::string_view room;
  std::string_view floors;
  std::string_view walls;
};
constexpr Palette kPalettes[] = {
    {"living", "eTeks#woodenFloor eTeks#oldWoodenFloor", "eTeks#roughcast eTeks#smallWhiteBricks"},
    {"bedroom", "eTeks#woodenFloor eTeks#oldWoodenFloor", "eTeks#roughcast"},
    {"office", "eTeks#oldWoodenFloor eTeks#woodenFloor", "eTeks#roughcast eTeks#marbleWall"},
    {"dining", "eTeks#woodenFloor eTeks#redTiles", "eTeks#roughcast eTeks#smallRedBricks"},
    {"kitchen", "eTeks#blackAndWhiteTiles eTeks#greyTile eTeks#redTiles",
     "eTeks#wallBeigeTile eTeks#roughcast"},
    {"bathroom", "eTeks#lightBlueTile eTeks#darkBlueTile eTeks#beigeTile",
     "eTeks#blueTiles eTeks#wallBeigeTile"},
    {"hallway", "eTeks#stoneTiles eTeks#pavingStone eTeks#greyTile", "eTeks#roughcast"},
    {"gym", "eTeks#greyTile eTeks#stoneTiles", "eTeks#smallWhiteBricks eTeks#roughcast"},
};

std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && s[i] == ' ') ++i;
    size_t j = i;
    while (j < s.size() && s[j] != ' ') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

struct PresetParams {
  float min_area, max_area;
  int32_t min_rooms, max_rooms;
};

// An item chosen for a role, with its fitted size in metres: x = width, y = height, z = depth.
struct Choice {
  const CatalogItem* item = nullptr;
  std::string_view role;
  Vec3f size;
  float elevation = 0;  // catalog elevation, metres
};

struct Placed {
  Rect fp;
  float y0 = 0, y1 = 0;
  int32_t item = -1;  // index into spec.items
  bool blocks = false;
  bool collides = true;  // rugs and mats lie flat and overlap furniture
  int32_t side = -1;     // wall side for wall items
  float t = 0;           // centre along that wall
};

struct Support {
  int32_t item;
  Rect top;
  float height;
  float yaw;
  std::string_view role;
};

struct RoomState {
  Rect rect;   // on the wall centre lines
  Rect inner;  // inside the wall faces
  std::string type;
  std::vector<Rect> door_zones;
  std::vector<std::pair<float, float>> door_seeds;    // (x, z) points just inside each door
  std::vector<std::pair<int32_t, float>> door_sides;  // (side, centre along it)
  std::vector<Placed> placed;
  std::vector<Support> supports;
  // Walkability scratch, reused across checks.
  int32_t nx = 0, nz = 0;
  std::vector<uint8_t> base_blocked, blocked, reached;
  std::vector<int32_t> queue;
};

struct ItemLookup {
  std::unordered_map<std::string_view, const CatalogItem*> by_id;
  const CatalogItem* find(std::string_view id) const {
    const auto it = by_id.find(id);
    return it == by_id.end() ? nullptr : it->second;
  }
};

class Generator {
 public:
  Generator(const ItemLookup& items, std::span<const Catalog::TileTexture> textures,
            const CategoryTable& table, std::string_view preset, std::string_view split,
            int32_t index)
      : items_(items),
        textures_(textures),
        table_(table),
        preset_(preset),
        set_(presetSet(preset)),
        rng_(0) {
    spec_.preset = std::string(preset);
    spec_.split = std::string(split);
    spec_.index = index;
    spec_.seed = houseSeed(split, index);
    rng_ = HouseRng(spec_.seed ^ rngPurpose(preset));
    habitat_ = set_ == "habitat";
  }

  HouseSpec run();

 private:
  // Layout.
  bool layout();
  void assignTypes();
  bool buildWalls();
  void assignTextures();
  // Furnishing.
  void furnish(int32_t room);
  void coverage();
  std::optional<Choice> pick(std::string_view role, bool prefer_parts = false);
  std::optional<Choice> pickCategory(std::string_view category);
  int32_t place(int32_t room, const Choice& c, Placement how);
  int32_t placeWall(int32_t room, const Choice& c, bool corner, int32_t only_side = -1,
                    float only_t = NAN);
  int32_t placeCentre(int32_t room, const Choice& c);
  int32_t placeSurface(int32_t room, const Choice& c, std::string_view support_role = {});
  int32_t placeWallMounted(int32_t room, const Choice& c, int32_t only_side = -1,
                           float only_t = NAN);
  int32_t placeBeside(int32_t room, int32_t host, const Choice& c, int32_t which);
  int32_t placeFront(int32_t room, int32_t host, const Choice& c, float gap, bool face_host);
  int32_t placeAround(int32_t room, int32_t host, std::string_view role, int32_t count);
  bool fits(RoomState& rs, const Placed& p, bool check_walk);
  bool walkable(RoomState& rs, const Placed* extra);
  int32_t commit(int32_t room, const Choice& c, Placed p, Vec3f position, float yaw,
                 int32_t support);
  void finish();
  bool forced(int32_t k) const { return (spec_.seed + static_cast<uint64_t>(k)) % 3 == 0; }
  int32_t roomOfType(std::string_view type);

  const ItemLookup& items_;
  std::span<const Catalog::TileTexture> textures_;
  const CategoryTable& table_;
  std::string_view preset_;
  std::string_view set_;
  HouseRng rng_;
  bool habitat_ = true;
  HouseSpec spec_;
  Rect footprint_;
  std::vector<RoomState> rooms_;
  std::vector<int32_t> item_support_;  // per spec item: index of its support item, -1 none
  std::map<std::string, int32_t, std::less<>> present_;  // category -> instances so far
};

PresetParams paramsOf(std::string_view set) {
  if (set == "habitat") return {80, 150, 5, 9};
  return {40, 70, 3, 5};
}

bool Generator::layout() {
  const PresetParams pp = paramsOf(set_);
  const float area = rng_.uniform(pp.min_area, pp.max_area);
  const float aspect = rng_.uniform(1.0f, 1.6f);
  const float width = snap(std::sqrt(area * aspect), 0.1f);
  const float depth = snap(area / width, 0.1f);
  footprint_ = {0, 0, width, depth};
  const int32_t want = rng_.range(pp.min_rooms, pp.max_rooms);
  std::vector<Rect> regions = {footprint_};
  while (static_cast<int32_t>(regions.size()) < want) {
    // Split the largest region that can hold two rooms across its longer side.
    int32_t best = -1;
    for (size_t i = 0; i < regions.size(); ++i) {
      const Rect& r = regions[i];
      if (std::max(r.w(), r.d()) < 2 * kMinRoomSide + 0.1f) continue;
      if (best < 0 || r.area() > regions[best].area()) best = static_cast<int32_t>(i);
    }
    if (best < 0) break;
    const Rect r = regions[best];
    const bool along_x = r.w() > r.d() || (r.w() == r.d() && rng_.chance(0.5f));
    const float len = along_x ? r.w() : r.d();
    float cut = snap(len * rng_.uniform(0.35f, 0.65f), 0.1f);
    cut = std::clamp(cut, kMinRoomSide, len - kMinRoomSide);
    cut = snap(cut, 0.1f);
    Rect a = r, b = r;
    if (along_x) {
      a.x1 = b.x0 = r.x0 + cut;
    } else {
      a.z1 = b.z0 = r.z0 + cut;
    }
    regions[best] = a;
    regions.push_back(b);
  }
  if (static_cast<int32_t>(regions.size()) < pp.min_rooms) return false;
  rooms_.clear();
  for (const Rect& r : regions) {
    RoomState rs;
    rs.rect = r;
    rs.inner = r.shrunk(kHalfWall);
    rooms_.push_back(std::move(rs));
  }
  return true;
}

void Generator::assignTypes() {
  std::vector<std::string_view> types;
  std::vector<std::string_view> extras;
  if (habitat_) {
    types = {"living", "kitchen", "bedroom", "bathroom"};
    extras = {"bedroom", "dining", "office", "bathroom", "gym", "hallway", "bedroom"};
    rng_.shuffle(extras);
  } else {
    types = {"living", "bedroom", "bathroom"};
    extras = {"office", "bedroom", "dining"};
    rng_.shuffle(extras);
    extras.insert(extras.begin(), "kitchen");
  }
  for (size_t i = 0; types.size() < rooms_.size() && i < extras.size(); ++i)
    types.push_back(extras[i]);
  while (types.size() < rooms_.size()) types.push_back("bedroom");
  // Larger rooms get the types that need more floor; bathrooms and hallways the smallest.
  auto rank = [](std::string_view t) {
    if (t == "living") return 0;
    if (t == "kitchen" || t == "dining") return 1;
    if (t == "bedroom") return 2;
    if (t == "office" || t == "gym") return 3;
    if (t == "hallway") return 4;
    return 5;
  };
  std::stable_sort(types.begin(), types.end(),
                   [&](std::string_view a, std::string_view b) { return rank(a) < rank(b); });
  std::vector<int32_t> order(rooms_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int32_t>(i);
  std::stable_sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
    return rooms_[a].rect.area() > rooms_[b].rect.area();
  });
  for (size_t i = 0; i < order.size(); ++i) rooms_[order[i]].type = std::string(types[i]);
}

// Walls lie on the footprint's outline and on every split line. Each line is cut wherever a
// room corner touches it, so every piece has exactly one room (or the outside) on each side.
bool Generator::buildWalls() {
  struct Line {
    bool along_x;  // the line runs along x at z = c, else along z at x = c
    float c, s0, s1;
  };
  std::vector<Line> lines;
  constexpr float kEps = 1e-3f;
  auto addLine = [&](bool along_x, float c, float s0, float s1) {
    for (Line& l : lines) {
      if (l.along_x == along_x && std::abs(l.c - c) < kEps && s0 <= l.s1 + kEps &&
          l.s0 <= s1 + kEps) {
        l.s0 = std::min(l.s0, s0);
        l.s1 = std::max(l.s1, s1);
        return;
      }
    }
    lines.push_back({along_x, c, s0, s1});
  };
  for (const RoomState& r : rooms_) {
    addLine(true, r.rect.z0, r.rect.x0, r.rect.x1);
    addLine(true, r.rect.z1, r.rect.x0, r.rect.x1);
    addLine(false, r.rect.x0, r.rect.z0, r.rect.z1);
    addLine(false, r.rect.x1, r.rect.z0, r.rect.z1);
  }
  // Lines on the same coordinate that overlap were merged above; merging can chain, so repeat.
  for (bool changed = true; changed;) {
    changed = false;
    for (size_t i = 0; i < lines.size() && !changed; ++i)
      for (size_t j = i + 1; j < lines.size() && !changed; ++j) {
        Line& a = lines[i];
        const Line& b = lines[j];
        if (a.along_x == b.along_x && std::abs(a.c - b.c) < kEps && b.s0 <= a.s1 + kEps &&
            a.s0 <= b.s1 + kEps) {
          a.s0 = std::min(a.s0, b.s0);
          a.s1 = std::max(a.s1, b.s1);
          lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(j));
          changed = true;
        }
      }
  }
  std::sort(lines.begin(), lines.end(), [](const Line& a, const Line& b) {
    if (a.along_x != b.along_x) return a.along_x;
    if (a.c != b.c) return a.c < b.c;
    return a.s0 < b.s0;
  });
  struct Adjacent {
    int32_t wall, a, b;
    float length;
  };
  std::vector<Adjacent> adjacent;
  for (const Line& l : lines) {
    std::vector<float> cuts = {l.s0, l.s1};
    for (const RoomState& r : rooms_) {
      const float lo = l.along_x ? r.rect.z0 : r.rect.x0;
      const float hi = l.along_x ? r.rect.z1 : r.rect.x1;
      if (std::abs(lo - l.c) > kEps && std::abs(hi - l.c) > kEps) continue;
      const float s0 = l.along_x ? r.rect.x0 : r.rect.z0;
      const float s1 = l.along_x ? r.rect.x1 : r.rect.z1;
      if (s0 > l.s0 + kEps && s0 < l.s1 - kEps) cuts.push_back(s0);
      if (s1 > l.s0 + kEps && s1 < l.s1 - kEps) cuts.push_back(s1);
    }
    std::sort(cuts.begin(), cuts.end());
    cuts.erase(std::unique(cuts.begin(), cuts.end(),
                           [&](float a, float b) { return std::abs(a - b) < kEps; }),
               cuts.end());
    for (size_t k = 0; k + 1 < cuts.size(); ++k) {
      const float m = 0.5f * (cuts[k] + cuts[k + 1]);
      // rooms[0] is on the side of the normal (-dz, dx): +z for a line along +x, -x for a line
      // along +z.
      int32_t side_room[2] = {-1, -1};
      for (size_t ri = 0; ri < rooms_.size(); ++ri) {
        const Rect& r = rooms_[ri].rect;
        const float s0 = l.along_x ? r.x0 : r.z0;
        const float s1 = l.along_x ? r.x1 : r.z1;
        if (m < s0 || m > s1) continue;
        if (l.along_x) {
          if (std::abs(r.z0 - l.c) < kEps) side_room[0] = static_cast<int32_t>(ri);
          if (std::abs(r.z1 - l.c) < kEps) side_room[1] = static_cast<int32_t>(ri);
        } else {
          if (std::abs(r.x1 - l.c) < kEps) side_room[0] = static_cast<int32_t>(ri);
          if (std::abs(r.x0 - l.c) < kEps) side_room[1] = static_cast<int32_t>(ri);
        }
      }
      if (side_room[0] < 0 && side_room[1] < 0) continue;
      HouseWall w;
      float s0 = cuts[k], s1 = cuts[k + 1];
      // Outer corners: stretch by half a thickness so the two outer walls close the corner.
      const bool outer = side_room[0] < 0 || side_room[1] < 0;
      if (outer) {
        const float lo = l.along_x ? footprint_.x0 : footprint_.z0;
        const float hi = l.along_x ? footprint_.x1 : footprint_.z1;
        if (std::abs(s0 - lo) < kEps) s0 -= kHalfWall;
        if (std::abs(s1 - hi) < kEps) s1 += kHalfWall;
      }
      w.a = l.along_x ? Vec2f{q(s0), q(l.c)} : Vec2f{q(l.c), q(s0)};
      w.b = l.along_x ? Vec2f{q(s1), q(l.c)} : Vec2f{q(l.c), q(s1)};
      w.thickness = kWallThickness;
      w.height = spec_.ceiling_height;
      w.rooms = {side_room[0], side_room[1]};
      if (side_room[0] >= 0 && side_room[1] >= 0)
        adjacent.push_back({static_cast<int32_t>(spec_.walls.size()), side_room[0], side_room[1],
                            cuts[k + 1] - cuts[k]});
      spec_.walls.push_back(std::move(w));
    }
  }
  // Doors: a random spanning tree of the rooms that share enough wall, then a few extra doors
  // (never into a bathroom, which keeps one door).
  std::vector<int32_t> parent(rooms_.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int32_t>(i);
  auto root = [&](int32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<Adjacent> candidates;
  for (const Adjacent& a : adjacent)
    if (a.length >= kMinDoorWall) candidates.push_back(a);
  rng_.shuffle(candidates);
  // Bathrooms are better reached from hallways and living rooms: try those edges first.
  std::stable_sort(candidates.begin(), candidates.end(), [&](const Adjacent& x, const Adjacent& y) {
    auto score = [&](const Adjacent& e) {
      const bool bath = rooms_[e.a].type == "bathroom" || rooms_[e.b].type == "bathroom";
      const bool hall = rooms_[e.a].type == "hallway" || rooms_[e.b].type == "hallway" ||
                        rooms_[e.a].type == "living" || rooms_[e.b].type == "living";
      return bath && !hall ? 1 : 0;
    };
    return score(x) < score(y);
  });
  auto addDoor = [&](const Adjacent& e) {
    HouseWall& w = spec_.walls[e.wall];
    const float len = length(w.b - w.a);
    const float margin = kDoorWidth / 2 + kHalfWall + 0.05f;
    const float offset = snap(rng_.uniform(margin, len - margin), 0.05f);
    w.doors.push_back({q(std::clamp(offset, margin, len - margin)), kDoorWidth, kDoorHeight});
  };
  std::vector<uint8_t> used(candidates.size(), 0);
  for (size_t i = 0; i < candidates.size(); ++i) {
    const int32_t ra = root(candidates[i].a), rb = root(candidates[i].b);
    if (ra == rb) continue;
    parent[ra] = rb;
    used[i] = 1;
    addDoor(candidates[i]);
  }
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (used[i]) continue;
    const Adjacent& e = candidates[i];
    if (rooms_[e.a].type == "bathroom" || rooms_[e.b].type == "bathroom") continue;
    if (rng_.chance(0.3f)) addDoor(e);
  }
  bool connected = true;
  for (size_t i = 0; i < rooms_.size(); ++i)
    connected = connected && root(static_cast<int32_t>(i)) == root(0);
  // Door clearances in both rooms: nothing stands within 1 m of a door, 0.65 m to either side.
  for (const HouseWall& w : spec_.walls) {
    const bool along_x = w.a.y == w.b.y;
    for (const HouseDoor& d : w.doors) {
      const float cx = along_x ? w.a.x + d.offset : w.a.x;
      const float cz = along_x ? w.a.y : w.a.y + d.offset;
      for (int32_t s = 0; s < 2; ++s) {
        const int32_t ri = w.rooms[s];
        if (ri < 0) continue;
        RoomState& rs = rooms_[ri];
        // Side 0 is +z (along x) or -x (along z) from the wall.
        const float dir = s == 0 ? (along_x ? 1.0f : -1.0f) : (along_x ? -1.0f : 1.0f);
        constexpr float kHalfZone = 0.65f, kDepth = 1.0f, kSeed = kHalfWall + 0.3f;
        Rect zone;
        if (along_x) {
          zone = {cx - kHalfZone, std::min(cz, cz + dir * kDepth), cx + kHalfZone,
                  std::max(cz, cz + dir * kDepth)};
          rs.door_seeds.push_back({cx, cz + dir * kSeed});
          rs.door_sides.push_back({dir > 0 ? 0 : 2, cx});
        } else {
          zone = {std::min(cx, cx + dir * kDepth), cz - kHalfZone, std::max(cx, cx + dir * kDepth),
                  cz + kHalfZone};
          rs.door_seeds.push_back({cx + dir * kSeed, cz});
          rs.door_sides.push_back({dir > 0 ? 3 : 1, cz});
        }
        rs.door_zones.push_back(zone);
      }
    }
  }
  return connected;
}

void Generator::assignTextures() {
  auto choose = [&](std::string_view ids, std::string_view category) -> std::string {
    std::vector<std::string_view> ok;
    for (std::string_view id : words(ids))
      for (const Catalog::TileTexture& t : textures_)
        if (t.id == id) ok.push_back(id);
    if (ok.empty())
      for (const Catalog::TileTexture& t : textures_)
        if (t.category == category) ok.push_back(t.id);
    if (ok.empty()) return "";
    return std::string(ok[rng_.below(static_cast<int32_t>(std::min<size_t>(ok.size(), 2)))]);
  };
  for (size_t i = 0; i < rooms_.size(); ++i) {
    const RoomState& r = rooms_[i];
    const Palette* pal = &kPalettes[0];
    for (const Palette& p : kPalettes)
      if (p.room == r.type) pal = &p;
    HouseRoom room;
    room.type = r.type;
    // Counter-clockwise seen from above: screen right is +x and screen up is -z.
    room.polygon = {{q(r.rect.x0), q(r.rect.z1)},
                    {q(r.rect.x1), q(r.rect.z1)},
                    {q(r.rect.x1), q(r.rect.z0)},
                    {q(r.rect.x0), q(r.rect.z0)}};
    room.floor_texture = choose(pal->floors, "Floor");
    room.wall_texture = choose(pal->walls, "Wall");
    spec_.rooms.push_back(std::move(room));
  }
}

std::optional<Choice> Generator::pick(std::string_view role, bool prefer_parts) {
  // A furniture role comes from the preset's own set first (a RoboTHOR Television is a tv),
  // then from the Habitat rows (beds, sofas) and the furnishing rows (lamps, fridges).
  for (std::string_view set : {set_, std::string_view("habitat"), std::string_view("furnish")}) {
    std::vector<const CatalogItem*> found;
    std::vector<const CatalogItem*> with_parts;
    for (const CategoryEntry* e : table_.byRole(set, role)) {
      const CatalogItem* item = items_.find(e->item_id);
      if (item == nullptr || item->width_cm <= 0 || item->depth_cm <= 0 || item->height_cm <= 0)
        continue;
      if (std::find(found.begin(), found.end(), item) != found.end()) continue;
      found.push_back(item);
      if (!table_.parts(preset_, item->id).empty()) with_parts.push_back(item);
    }
    if (found.empty()) continue;
    const std::vector<const CatalogItem*>& from =
        prefer_parts && !with_parts.empty() ? with_parts : found;
    const CatalogItem* item = from[rng_.below(static_cast<int32_t>(from.size()))];
    Choice c;
    c.item = item;
    c.role = role;
    c.size = {q(item->width_cm / 100), q(item->height_cm / 100), q(item->depth_cm / 100)};
    c.elevation = item->elevation_cm / 100;
    return c;
  }
  return std::nullopt;
}

std::optional<Choice> Generator::pickCategory(std::string_view category) {
  std::vector<const CategoryEntry*> entries = table_.items(preset_, category);
  rng_.shuffle(entries);
  for (const CategoryEntry* e : entries) {
    const CatalogItem* item = items_.find(e->item_id);
    if (item == nullptr || e->role == "-" || roleInfo(e->role) == nullptr) continue;
    Choice c;
    c.item = item;
    c.role = roleInfo(e->role)->role;
    c.size = {q(item->width_cm / 100), q(item->height_cm / 100), q(item->depth_cm / 100)};
    c.elevation = item->elevation_cm / 100;
    return c;
  }
  return std::nullopt;
}

bool Generator::walkable(RoomState& rs, const Placed* extra) {
  if (rs.door_seeds.empty()) return true;
  if (rs.nx == 0) {
    rs.nx = std::max(1, static_cast<int32_t>(std::ceil(rs.inner.w() / kCell)));
    rs.nz = std::max(1, static_cast<int32_t>(std::ceil(rs.inner.d() / kCell)));
    rs.base_blocked.assign(static_cast<size_t>(rs.nx) * rs.nz, 0);
    for (int32_t z = 0; z < rs.nz; ++z)
      for (int32_t x = 0; x < rs.nx; ++x) {
        const float cx = rs.inner.x0 + (x + 0.5f) * kCell, cz = rs.inner.z0 + (z + 0.5f) * kCell;
        if (cx < rs.inner.x0 + kClearance || cx > rs.inner.x1 - kClearance ||
            cz < rs.inner.z0 + kClearance || cz > rs.inner.z1 - kClearance)
          rs.base_blocked[z * rs.nx + x] = 1;
      }
  }
  rs.blocked = rs.base_blocked;
  auto mark = [&](const Rect& fp) {
    const Rect r = {fp.x0 - kClearance, fp.z0 - kClearance, fp.x1 + kClearance, fp.z1 + kClearance};
    const int32_t xa = std::max(0, static_cast<int32_t>((r.x0 - rs.inner.x0) / kCell));
    const int32_t xb = std::min(rs.nx - 1, static_cast<int32_t>((r.x1 - rs.inner.x0) / kCell));
    const int32_t za = std::max(0, static_cast<int32_t>((r.z0 - rs.inner.z0) / kCell));
    const int32_t zb = std::min(rs.nz - 1, static_cast<int32_t>((r.z1 - rs.inner.z0) / kCell));
    for (int32_t z = za; z <= zb; ++z)
      for (int32_t x = xa; x <= xb; ++x) {
        const float cx = rs.inner.x0 + (x + 0.5f) * kCell, cz = rs.inner.z0 + (z + 0.5f) * kCell;
        if (cx > r.x0 && cx < r.x1 && cz > r.z0 && cz < r.z1) rs.blocked[z * rs.nx + x] = 1;
      }
  };
  for (const Placed& p : rs.placed)
    if (p.blocks) mark(p.fp);
  if (extra != nullptr && extra->blocks) mark(extra->fp);
  auto cellOf = [&](float x, float z) {
    const int32_t cx = std::clamp(static_cast<int32_t>((x - rs.inner.x0) / kCell), 0, rs.nx - 1);
    const int32_t cz = std::clamp(static_cast<int32_t>((z - rs.inner.z0) / kCell), 0, rs.nz - 1);
    return cz * rs.nx + cx;
  };
  rs.reached.assign(rs.blocked.size(), 0);
  rs.queue.clear();
  const int32_t start = cellOf(rs.door_seeds[0].first, rs.door_seeds[0].second);
  if (rs.blocked[start]) return false;
  rs.reached[start] = 1;
  rs.queue.push_back(start);
  for (size_t head = 0; head < rs.queue.size(); ++head) {
    const int32_t c = rs.queue[head];
    const int32_t x = c % rs.nx, z = c / rs.nx;
    const int32_t next[4][2] = {{x - 1, z}, {x + 1, z}, {x, z - 1}, {x, z + 1}};
    for (const auto& n : next) {
      if (n[0] < 0 || n[0] >= rs.nx || n[1] < 0 || n[1] >= rs.nz) continue;
      const int32_t k = n[1] * rs.nx + n[0];
      if (rs.blocked[k] || rs.reached[k]) continue;
      rs.reached[k] = 1;
      rs.queue.push_back(k);
    }
  }
  for (const auto& [x, z] : rs.door_seeds)
    if (!rs.reached[cellOf(x, z)]) return false;
  // Every blocking item must stay within reach of the free floor.
  auto approachable = [&](const Rect& fp) {
    const float reach = kClearance + kApproach;
    const int32_t xa = std::max(0, static_cast<int32_t>((fp.x0 - reach - rs.inner.x0) / kCell));
    const int32_t xb =
        std::min(rs.nx - 1, static_cast<int32_t>((fp.x1 + reach - rs.inner.x0) / kCell));
    const int32_t za = std::max(0, static_cast<int32_t>((fp.z0 - reach - rs.inner.z0) / kCell));
    const int32_t zb =
        std::min(rs.nz - 1, static_cast<int32_t>((fp.z1 + reach - rs.inner.z0) / kCell));
    for (int32_t z = za; z <= zb; ++z)
      for (int32_t x = xa; x <= xb; ++x) {
        if (!rs.reached[z * rs.nx + x]) continue;
        const float cx = rs.inner.x0 + (x + 0.5f) * kCell, cz = rs.inner.z0 + (z + 0.5f) * kCell;
        if (distanceToRect(cx, cz, fp) <= reach) return true;
      }
    return false;
  };
  for (const Placed& p : rs.placed)
    if (p.blocks && !approachable(p.fp)) return false;
  if (extra != nullptr && extra->blocks && !approachable(extra->fp)) return false;
  return true;
}

bool Generator::fits(RoomState& rs, const Placed& p, bool check_walk) {
  if (!rs.inner.shrunk(0.005f).contains(p.fp)) return false;
  if (p.y1 > spec_.ceiling_height - 0.05f) return false;
  for (const Rect& z : rs.door_zones)
    if (p.y0 < kDoorHeight + 0.1f && z.overlaps(p.fp)) return false;
  if (p.collides) {
    for (const Placed& o : rs.placed) {
      if (!o.collides) continue;
      if (!o.fp.overlaps(p.fp, 0.002f)) continue;  // keep 2 mm apart, past rounding
      if (p.y0 < o.y1 - 0.005f && o.y0 < p.y1 - 0.005f) return false;
    }
  }
  return !check_walk || !p.blocks || walkable(rs, &p);
}

int32_t Generator::commit(int32_t room, const Choice& c, Placed p, Vec3f position, float yaw,
                          int32_t support) {
  RoomState& rs = rooms_[room];
  PlacedItem item;
  item.item_id = c.item->id;
  item.category = std::string(table_.categoryOf(preset_, c.item->id));
  item.role = std::string(c.role);
  item.room = room;
  item.position = {q(position.x), q(position.y), q(position.z)};
  item.yaw = qYaw(yaw);
  item.size = c.size;
  const int32_t index = static_cast<int32_t>(spec_.items.size());
  if (!item.category.empty()) ++present_[item.category];
  for (const CategoryEntry* e : table_.parts(preset_, c.item->id)) ++present_[e->category];
  spec_.items.push_back(std::move(item));
  item_support_.push_back(support);
  p.item = index;
  rs.placed.push_back(p);
  const float top = p.y1;
  if (isSupportRole(c.role) && top >= 0.35f && top <= 1.15f) {
    const Rect t = p.fp.shrunk(0.03f);
    if (t.w() > 0.1f && t.d() > 0.1f) rs.supports.push_back({index, t, top, yaw, c.role});
  }
  return index;
}

// Footprint of an item of width w and depth d turned to face into the room from `side`.
Rect wallFootprint(const Rect& inner, int32_t side, float t, float w, float d) {
  switch (side) {
    case 0:
      return {t - w / 2, inner.z0 + kWallGap, t + w / 2, inner.z0 + kWallGap + d};
    case 1:
      return {inner.x1 - kWallGap - d, t - w / 2, inner.x1 - kWallGap, t + w / 2};
    case 2:
      return {t - w / 2, inner.z1 - kWallGap - d, t + w / 2, inner.z1 - kWallGap};
    default:
      return {inner.x0 + kWallGap, t - w / 2, inner.x0 + kWallGap + d, t + w / 2};
  }
}

int32_t Generator::placeWall(int32_t room, const Choice& c, bool corner, int32_t only_side,
                             float only_t) {
  RoomState& rs = rooms_[room];
  std::vector<int32_t> sides = {0, 1, 2, 3};
  rng_.shuffle(sides);
  if (only_side >= 0) sides = {only_side};
  const float w = c.size.x, d = c.size.z;
  const bool blocks = c.elevation < 1.0f;
  for (int32_t side : sides) {
    const bool along_x = side == 0 || side == 2;
    const float lo = (along_x ? rs.inner.x0 : rs.inner.z0) + w / 2 + kWallGap;
    const float hi = (along_x ? rs.inner.x1 : rs.inner.z1) - w / 2 - kWallGap;
    if (hi < lo) continue;
    std::vector<float> ts;
    if (!std::isnan(only_t)) {
      ts.push_back(only_t);
    } else if (corner) {
      ts = {lo, hi};
      if (rng_.chance(0.5f)) std::swap(ts[0], ts[1]);
    } else {
      for (int32_t k = 0; k < 8; ++k) ts.push_back(snap(rng_.uniform(lo, hi), 0.01f));
      ts.push_back(lo);
      ts.push_back(hi);
    }
    for (float t : ts) {
      if (t < lo - 1e-4f || t > hi + 1e-4f) continue;
      Placed p;
      p.fp = wallFootprint(rs.inner, side, t, w, d);
      p.y0 = c.elevation;
      p.y1 = c.elevation + c.size.y;
      p.blocks = blocks;
      p.side = side;
      p.t = t;
      if (!fits(rs, p, true)) continue;
      const Vec3f pos = {0.5f * (p.fp.x0 + p.fp.x1), c.elevation, 0.5f * (p.fp.z0 + p.fp.z1)};
      return commit(room, c, p, pos, kSideYaw[side], -1);
    }
  }
  return -1;
}

int32_t Generator::placeWallMounted(int32_t room, const Choice& c, int32_t only_side,
                                    float only_t) {
  Choice mounted = c;
  if (mounted.elevation <= 0) mounted.elevation = roleInfo(c.role)->elevation;
  return placeWall(room, mounted, false, only_side, only_t);
}

int32_t Generator::placeCentre(int32_t room, const Choice& c) {
  RoomState& rs = rooms_[room];
  const bool flat = c.size.y < 0.05f;
  for (int32_t k = 0; k < 12; ++k) {
    const bool turned = rng_.chance(0.5f);
    const float w = turned ? c.size.z : c.size.x, d = turned ? c.size.x : c.size.z;
    const float margin = flat ? 0.3f : 0.75f;
    const float xl = rs.inner.x0 + margin + w / 2, xh = rs.inner.x1 - margin - w / 2;
    const float zl = rs.inner.z0 + margin + d / 2, zh = rs.inner.z1 - margin - d / 2;
    if (xh < xl || zh < zl) continue;
    // Near the middle: free-standing furniture sits in the open part of the room.
    const float cx = snap(0.5f * (xl + xh) + 0.5f * (xh - xl) * rng_.uniform(-1, 1), 0.01f);
    const float cz = snap(0.5f * (zl + zh) + 0.5f * (zh - zl) * rng_.uniform(-1, 1), 0.01f);
    Placed p;
    p.fp = {cx - w / 2, cz - d / 2, cx + w / 2, cz + d / 2};
    p.y0 = 0;
    p.y1 = c.size.y;
    p.blocks = !flat;
    p.collides = !flat;
    if (!fits(rs, p, true)) continue;
    const float yaw = (turned ? kPi / 2 : 0.0f) + (rng_.chance(0.5f) ? kPi : 0.0f);
    return commit(room, c, p, {cx, 0, cz}, yaw > kPi ? yaw - 2 * kPi : yaw, -1);
  }
  return -1;
}

int32_t Generator::placeSurface(int32_t room, const Choice& c, std::string_view support_role) {
  RoomState& rs = rooms_[room];
  std::vector<int32_t> order;
  for (size_t i = 0; i < rs.supports.size(); ++i)
    if (support_role.empty() || rs.supports[i].role == support_role)
      order.push_back(static_cast<int32_t>(i));
  rng_.shuffle(order);
  for (int32_t si : order) {
    const Support s = rs.supports[si];
    for (int32_t k = 0; k < 6; ++k) {
      // Face the way the support faces, or a quarter turn from it for small things.
      const int32_t quarter = support_role.empty() && c.size.x < 0.4f ? rng_.below(4) : 0;
      const bool turned =
          (quarter % 2 == 1) != (std::abs(std::sin(s.yaw)) > 0.5f);  // footprint axes swap
      const float w = turned ? c.size.z : c.size.x, d = turned ? c.size.x : c.size.z;
      const float xl = s.top.x0 + w / 2, xh = s.top.x1 - w / 2;
      const float zl = s.top.z0 + d / 2, zh = s.top.z1 - d / 2;
      if (xh < xl || zh < zl) break;
      const float cx = snap(rng_.uniform(xl, xh), 0.01f), cz = snap(rng_.uniform(zl, zh), 0.01f);
      Placed p;
      p.fp = {cx - w / 2, cz - d / 2, cx + w / 2, cz + d / 2};
      p.y0 = s.height;
      p.y1 = s.height + c.size.y;
      p.blocks = false;
      if (!fits(rs, p, false)) continue;
      float yaw = s.yaw + quarter * (kPi / 2);
      while (yaw > kPi + 1e-3f) yaw -= 2 * kPi;
      return commit(room, c, p, {cx, s.height, cz}, yaw, s.item);
    }
  }
  return -1;
}

// Next to a wall item (a nightstand by the bed): which = 0 before it along the wall, 1 after.
int32_t Generator::placeBeside(int32_t room, int32_t host, const Choice& c, int32_t which) {
  RoomState& rs = rooms_[room];
  const Placed* h = nullptr;
  for (const Placed& p : rs.placed)
    if (p.item == host) h = &p;
  if (h == nullptr || h->side < 0) return -1;
  const bool along_x = h->side == 0 || h->side == 2;
  const float half = 0.5f * (along_x ? h->fp.w() : h->fp.d());
  const float t = h->t + (which == 0 ? -1.0f : 1.0f) * (half + c.size.x / 2 + 0.03f);
  return placeWall(room, c, false, h->side, t);
}

// In front of a wall item, facing the same way (a coffee table before the sofa) or facing it
// (the chair at a desk).
int32_t Generator::placeFront(int32_t room, int32_t host, const Choice& c, float gap,
                              bool face_host) {
  RoomState& rs = rooms_[room];
  const Placed* h = nullptr;
  for (const Placed& p : rs.placed)
    if (p.item == host) h = &p;
  if (h == nullptr || h->side < 0) return -1;
  const int32_t side = h->side;
  const float w = c.size.x, d = c.size.z;
  const bool along_x = side == 0 || side == 2;
  Rect fp;
  // Across the wall the footprint is d deep; along it w wide (the same axes as the host's).
  if (side == 0) fp = {h->t - w / 2, h->fp.z1 + gap, h->t + w / 2, h->fp.z1 + gap + d};
  if (side == 2) fp = {h->t - w / 2, h->fp.z0 - gap - d, h->t + w / 2, h->fp.z0 - gap};
  if (side == 1) fp = {h->fp.x0 - gap - d, h->t - w / 2, h->fp.x0 - gap, h->t + w / 2};
  if (side == 3) fp = {h->fp.x1 + gap, h->t - w / 2, h->fp.x1 + gap + d, h->t + w / 2};
  (void)along_x;
  Placed p;
  p.fp = fp;
  p.y0 = 0;
  p.y1 = c.size.y;
  p.blocks = true;
  if (!fits(rs, p, true)) return -1;
  float yaw = kSideYaw[side] + (face_host ? kPi : 0.0f);
  while (yaw > kPi + 1e-3f) yaw -= 2 * kPi;
  return commit(room, c, p, {0.5f * (fp.x0 + fp.x1), 0, 0.5f * (fp.z0 + fp.z1)}, yaw, -1);
}

// Chairs (or stools) around a free-standing table, each facing it.
int32_t Generator::placeAround(int32_t room, int32_t host, std::string_view role, int32_t count) {
  RoomState& rs = rooms_[room];
  const Placed* hp = nullptr;
  for (const Placed& p : rs.placed)
    if (p.item == host) hp = &p;
  if (hp == nullptr) return 0;
  const Rect table = hp->fp;
  const std::optional<Choice> chair = pick(role);
  if (!chair) return 0;
  const float w = chair->size.x, d = chair->size.z;
  struct Seat {
    float x, z;
    int32_t side;
  };
  std::vector<Seat> seats;
  // Seat sides as wall sides: a chair at the table's low-z edge faces +z (side 0), and so on.
  for (int32_t side = 0; side < 4; ++side) {
    const bool along_x = side == 0 || side == 2;
    const float len = along_x ? table.w() : table.d();
    const int32_t n = std::max(1, static_cast<int32_t>(len / (w + 0.15f)));
    for (int32_t k = 0; k < std::min(n, 2); ++k) {
      const float t = (along_x ? table.x0 : table.z0) + len * (k + 0.5f) / std::min(n, 2);
      const float off = 0.02f + d / 2;
      if (side == 0) seats.push_back({t, table.z0 - off, 0});
      if (side == 2) seats.push_back({t, table.z1 + off, 2});
      if (side == 3) seats.push_back({table.x0 - off, t, 3});
      if (side == 1) seats.push_back({table.x1 + off, t, 1});
    }
  }
  rng_.shuffle(seats);
  int32_t placed = 0;
  for (const Seat& s : seats) {
    if (placed >= count) break;
    const bool along_x = s.side == 0 || s.side == 2;
    const float fw = along_x ? w : d, fd = along_x ? d : w;
    Placed p;
    p.fp = {s.x - fw / 2, s.z - fd / 2, s.x + fw / 2, s.z + fd / 2};
    p.y0 = 0;
    p.y1 = chair->size.y;
    p.blocks = true;
    if (!fits(rs, p, true)) continue;
    commit(room, *chair, p, {s.x, 0, s.z}, kSideYaw[s.side], -1);
    ++placed;
  }
  return placed;
}

int32_t Generator::place(int32_t room, const Choice& c, Placement how) {
  switch (how) {
    case Placement::kWall:
      return placeWall(room, c, false);
    case Placement::kCorner:
      return placeWall(room, c, true);
    case Placement::kCentre:
      return placeCentre(room, c);
    case Placement::kSurface:
      return placeSurface(room, c);
    case Placement::kWallMounted:
      return placeWallMounted(room, c);
    case Placement::kNone:
      return -1;
  }
  return -1;
}

int32_t Generator::roomOfType(std::string_view type) {
  for (size_t i = 0; i < rooms_.size(); ++i)
    if (rooms_[i].type == type) return static_cast<int32_t>(i);
  return -1;
}

// Room programs: the furniture a room of each type gets, biggest first so it finds a wall.
void Generator::furnish(int32_t room) {
  const std::string type = rooms_[room].type;
  auto add = [&](std::string_view role, float p = 1.0f, bool prefer_parts = false) -> int32_t {
    if (!rng_.chance(p)) return -1;
    const std::optional<Choice> c = pick(role, prefer_parts);
    if (!c) return -1;
    return place(room, *c, roleInfo(role)->placement);
  };
  auto addN = [&](std::string_view role, int32_t n, float p = 1.0f) {
    for (int32_t i = 0; i < n; ++i) add(role, p);
  };
  const bool cushions = habitat_ && (forced(0) || rng_.chance(0.5f));
  if (type == "living") {
    std::optional<Choice> sofa = pick("sofa", cushions);
    const int32_t s = sofa ? placeWall(room, *sofa, false) : -1;
    if (s >= 0) {
      if (std::optional<Choice> t = pick("coffee_table")) placeFront(room, s, *t, 0.4f, false);
      // The TV faces the sofa from the opposite wall when it can.
      int32_t opposite = 0;
      for (const Placed& p : rooms_[room].placed)
        if (p.item == s) opposite = (p.side + 2) % 4;
      std::string_view tv_role = rng_.chance(0.6f) ? "tv_stand" : "tv_unit";
      if (std::optional<Choice> tv = pick(tv_role)) {
        int32_t stand = placeWall(room, *tv, false, opposite);
        if (stand < 0) stand = placeWall(room, *tv, false);
        if (stand >= 0 && tv_role == "tv_stand")
          if (std::optional<Choice> screen = pick("tv")) placeSurface(room, *screen, "tv_stand");
      }
    } else {
      add("tv_stand");
    }
    if (habitat_ && (forced(1) || rng_.chance(0.2f))) add("fireplace");
    addN("armchair", rng_.range(0, 2));
    add("bookcase", 0.4f);
    add("piano", 0.1f);
    add("floor_lamp", 0.6f);
    addN("floor_plant", rng_.range(0, 2));
    add("radiator", 0.3f);
    add("pouf", habitat_ && forced(2) ? 1.0f : 0.2f);
    addN("wall_picture", rng_.range(0, 2));
    add("rug", 0.5f);
    add("small_plant", 0.5f);
    add("table_lamp", 0.5f);
    add("photo_frame", 0.4f);
    add("decor", 0.4f);
  } else if (type == "kitchen") {
    // A run of counters with the sink and appliances along one or two walls.
    std::vector<std::string_view> run = {"fridge",  "kitchen_sink", "counter", "appliance",
                                         "counter", "appliance",    "counter"};
    if (rng_.chance(0.3f)) run.push_back("kitchen_tall");
    std::vector<int32_t> lower;
    for (std::string_view role : run)
      if (const int32_t i = add(role); i >= 0 && role != "fridge" && role != "kitchen_tall")
        lower.push_back(i);
    // Upper cabinets above some of the lower ones.
    for (int32_t i : lower) {
      if (!rng_.chance(0.6f)) continue;
      const Placed* lp = nullptr;
      for (const Placed& p : rooms_[room].placed)
        if (p.item == i) lp = &p;
      if (lp == nullptr) continue;
      if (std::optional<Choice> up = pick("kitchen_upper"))
        placeWallMounted(room, *up, lp->side, lp->t);
    }
    const bool stools = habitat_ && (forced(3) || rng_.chance(0.3f));
    if (rooms_[room].rect.area() > 11 && rng_.chance(stools ? 0.8f : 0.4f)) {
      if (const int32_t isl = add("island"); isl >= 0) placeAround(room, isl, "stool", 2);
    } else if (rng_.chance(0.5f)) {
      if (const int32_t t = add("dining_table"); t >= 0) placeAround(room, t, "dining_chair", 2);
    }
    if (stools && present_.count("stool") == 0) add("stool");
    add("microwave", 0.6f);
    add("garbage_can", 0.5f);
    add("small_plant", 0.3f);
    add("towel", habitat_ ? 0.2f : 0.0f);
  } else if (type == "dining") {
    if (const int32_t t = add("dining_table"); t >= 0)
      placeAround(room, t, "dining_chair", rng_.range(2, 6));
    add("cupboard", 0.6f);
    add("floor_plant", 0.5f);
    addN("wall_picture", rng_.range(0, 2));
    add("small_plant", 0.4f);
    add("photo_frame", 0.3f);
  } else if (type == "bedroom") {
    std::optional<Choice> bed = pick("bed", cushions);
    const int32_t b = bed ? placeWall(room, *bed, false) : -1;
    if (b >= 0) {
      for (int32_t which = 0; which < 2; ++which)
        if (rng_.chance(0.8f))
          if (std::optional<Choice> n = pick("nightstand")) placeBeside(room, b, *n, which);
    }
    add("wardrobe", 0.9f);
    add("dresser", 0.5f);
    const bool clothes = habitat_ && (forced(4) || rng_.chance(0.2f));
    if (clothes) {
      add("clothes_rack", 0.6f);
      add("folded_clothes");
    }
    if (rng_.chance(0.25f))
      if (std::optional<Choice> desk = pick("desk"))
        if (const int32_t d = placeWall(room, *desk, false); d >= 0)
          if (std::optional<Choice> chair = pick("office_chair"))
            placeFront(room, d, *chair, 0.05f, true);
    add("bench", habitat_ && forced(5) ? 0.7f : 0.15f);
    add("floor_plant", 0.3f);
    add("wall_picture", 0.6f);
    add("rug", 0.3f);
    add("table_lamp", 0.7f);
    add("table_lamp", 0.3f);
    add("tv_stand", 0.15f);
  } else if (type == "bathroom") {
    const bool tub_first = rng_.chance(habitat_ && forced(6) ? 1.0f : 0.5f);
    add("toilet");
    add("bath_sink");
    if (tub_first) {
      if (add("bathtub") < 0) add("shower");
    } else {
      if (add("shower") < 0) add("bathtub");
    }
    add("towel", 0.8f);
    add("towel", 0.3f);
    add("towel_surface", 0.2f);
    add("stool", 0.15f);
    add("garbage_can", 0.4f);
    add("bath_mat", 0.5f);
  } else if (type == "office") {
    if (std::optional<Choice> desk = pick("desk")) {
      if (const int32_t d = placeWall(room, *desk, false); d >= 0) {
        if (std::optional<Choice> chair = pick("office_chair"))
          placeFront(room, d, *chair, 0.05f, true);
        if (std::optional<Choice> m = pick("monitor"); m && rng_.chance(0.7f))
          placeSurface(room, *m, "desk");
        if (std::optional<Choice> l = pick("table_lamp"); l && rng_.chance(0.6f))
          placeSurface(room, *l, "desk");
      }
    }
    add("bookcase", 0.7f);
    add("filing_cabinet", 0.5f);
    add("armchair", 0.3f);
    add("gym", habitat_ && forced(7) && roomOfType("gym") < 0 ? 0.8f : 0.05f);
    add("floor_plant", 0.5f);
    add("wall_picture", 0.4f);
    add("garbage_can", 0.5f);
  } else if (type == "gym") {
    addN("gym", rng_.range(1, 3));
    add("bench", 0.5f);
    add("wall_tv", 0.3f);
    add("floor_plant", 0.3f);
  } else if (type == "hallway") {
    add("bench", 0.5f);
    add("cupboard", 0.3f);
    add("clothes_rack", 0.2f);
    add("floor_plant", 0.5f);
    addN("wall_picture", rng_.range(0, 2));
  }
}

// Makes each category of the preset likely in every house and certain across a few: a category
// is required when (seed + its index) % 3 == 0 (so any three consecutive houses of a split have
// them all, when they fit), and RoboTHOR objects come several to a house.
void Generator::coverage() {
  const auto cats = table_.categories(preset_);
  for (size_t k = 0; k < cats.size(); ++k) {
    const std::string_view cat = cats[k];
    int32_t want = forced(static_cast<int32_t>(k) + 8) ? 1 : 0;
    if (!habitat_) want += (rng_.chance(0.6f) ? 1 : 0) + (rng_.chance(0.25f) ? 1 : 0);
    const auto it = present_.find(cat);
    int32_t have = it == present_.end() ? 0 : it->second;
    for (int32_t attempt = 0; have < want && attempt < 6; ++attempt) {
      const std::optional<Choice> c = pickCategory(cat);
      if (!c) break;
      const RoleInfo* info = roleInfo(c->role);
      std::vector<int32_t> candidates;
      for (std::string_view type : words(info->rooms))
        for (size_t r = 0; r < rooms_.size(); ++r)
          if (rooms_[r].type == type) candidates.push_back(static_cast<int32_t>(r));
      if (attempt >= 3)  // any room will do rather than none
        for (size_t r = 0; r < rooms_.size(); ++r) candidates.push_back(static_cast<int32_t>(r));
      for (int32_t r : candidates) {
        if (place(r, *c, info->placement) >= 0) {
          const auto now = present_.find(cat);
          have = now == present_.end() ? 0 : now->second;
          break;
        }
      }
    }
  }
}

// Instance ids: floor and ceiling of each room, then walls, then items in placement order,
// then the items' sub-mesh parts.
void Generator::finish() {
  int32_t next = 1;
  for (HouseRoom& r : spec_.rooms) {
    r.floor_instance = next++;
    r.ceiling_instance = next++;
  }
  for (HouseWall& w : spec_.walls) w.instance = next++;
  const int32_t first_item = next;
  for (size_t i = 0; i < spec_.items.size(); ++i) {
    spec_.items[i].instance = next++;
    const int32_t s = item_support_[i];
    spec_.items[i].support = s >= 0 ? first_item + s : 0;
  }
  addSubmeshInstances(table_, spec_, next);
}

HouseSpec Generator::run() {
  spec_.ceiling_height = q(snap(rng_.uniform(2.5f, habitat_ ? 2.8f : 2.7f), 0.05f));
  // A layout can fail to give every room a door; the next draw of the same stream is tried.
  for (int32_t attempt = 0;; ++attempt) {
    COW_ASSERT(attempt < 100);
    spec_.walls.clear();
    if (!layout()) continue;
    assignTypes();
    if (buildWalls()) break;
  }
  assignTextures();
  for (size_t r = 0; r < rooms_.size(); ++r) furnish(static_cast<int32_t>(r));
  coverage();
  finish();
  return std::move(spec_);
}

}  // namespace

void addSubmeshInstances(const CategoryTable& table, HouseSpec& spec, int32_t next) {
  for (const PlacedItem& item : spec.items) {
    for (const CategoryEntry* e : table.parts(spec.preset, item.item_id)) {
      SubmeshInstance s;
      s.instance = next++;
      s.item_instance = item.instance;
      s.category = e->category;
      s.selector = e->selector;
      s.parts = e->parts;
      spec.submeshes.push_back(std::move(s));
    }
  }
}

uint64_t houseSeedBase(std::string_view split) {
  if (split == "train") return 0;
  if (split == "val") return 1'000'000;
  if (split == "test") return 2'000'000;
  throw Error(std::string(split), "unknown split (expected train, val or test)");
}

uint64_t houseSeed(std::string_view split, int32_t index) {
  const uint64_t base = houseSeedBase(split);
  if (index < 0 || index >= kHousesPerSplit)
    throw Error(std::string(split), "house index " + std::to_string(index) + " out of range [0, " +
                                        std::to_string(kHousesPerSplit) + ")");
  return base + static_cast<uint64_t>(index);
}

HouseSpec generateHouse(std::span<const CatalogItem> items,
                        std::span<const Catalog::TileTexture> textures, const CategoryTable& table,
                        std::string_view preset, std::string_view split, int32_t index) {
  presetSet(preset);  // throws for an unknown preset
  if (preset == kSh3dExamplesPreset)
    throw Error(std::string(preset),
                "houses are imported from Sweet Home 3D's example homes, "
                "not generated (cow scenes gen --preset sh3d-examples)");
  houseSeed(split, index);
  ItemLookup lookup;
  lookup.by_id.reserve(items.size());
  for (const CatalogItem& item : items) lookup.by_id.emplace(item.id, &item);
  return Generator(lookup, textures, table, preset, split, index).run();
}

HouseSpec generateHouse(const Catalog& catalog, const CategoryTable& table, std::string_view preset,
                        std::string_view split, int32_t index) {
  return generateHouse(catalog.items(), catalog.textures(), table, preset, split, index);
}

}  // namespace cow
