#include "scenes/procedural_models.hpp"

#include <cmath>
#include <span>

#include "scenes/obj_model.hpp"

namespace cow {
namespace {

// A profile point of a solid of revolution: distance along the axis and radius, in cm.
struct ProfilePoint {
  float along, radius;
};

// A regulation wooden bat: 84 cm long, 7 cm barrel, 2.5-2.7 cm handle, a flared knob.
constexpr ProfilePoint kBatProfile[] = {
    {0.0f, 0.0f},  {0.0f, 2.1f},  {0.6f, 2.3f},  {1.4f, 2.0f},  {2.6f, 1.3f},  {30.0f, 1.35f},
    {50.0f, 2.2f}, {64.0f, 3.3f}, {72.0f, 3.5f}, {82.5f, 3.4f}, {83.6f, 2.2f}, {84.0f, 0.0f}};

// An apple about 8 cm wide and 7.5 cm tall, with dimples at the stalk and the calyx.
constexpr ProfilePoint kAppleProfile[] = {{0.4f, 0.0f}, {0.0f, 1.4f}, {0.5f, 2.8f},
                                          {2.0f, 3.8f}, {3.8f, 4.0f}, {5.5f, 3.7f},
                                          {7.0f, 2.8f}, {7.5f, 1.5f}, {6.9f, 0.0f}};

enum class Axis { kX, kY };

// Revolves `profile` about the X axis (lying on its side) or the Y axis (upright); one group,
// one material, outward-facing triangles. Units are the profile's (cm): fitModel scales.
Model lathe(const std::string& item_id, std::span<const ProfilePoint> profile, Axis axis,
            const Material& material) {
  constexpr uint32_t kSegments = 24;
  Model model;
  model.item_id = item_id;
  model.group_names = {"body"};
  model.materials = {material};
  const float length = profile.back().along > profile.front().along ? profile.back().along : 1.0f;
  for (const ProfilePoint& point : profile) {
    for (uint32_t s = 0; s < kSegments; ++s) {
      const float a = 2.0f * kPi * static_cast<float>(s) / kSegments;
      const float c = point.radius * std::cos(a), d = point.radius * std::sin(a);
      // Both frames are right-handed (axis, c, d) so one winding faces outwards in each.
      model.positions.push_back(axis == Axis::kX ? Vec3f{point.along, c, d}
                                                 : Vec3f{d, point.along, c});
      model.uvs.push_back({static_cast<float>(s) / kSegments, point.along / length});
    }
  }
  for (uint32_t i = 0; i + 1 < profile.size(); ++i) {
    for (uint32_t s = 0; s < kSegments; ++s) {
      const uint32_t a = i * kSegments + s;
      const uint32_t b = i * kSegments + (s + 1) % kSegments;
      model.triangles.push_back({a, b, a + kSegments});
      model.triangles.push_back({b, b + kSegments, a + kSegments});
    }
  }
  model.triangle_material.assign(model.triangles.size(), 0);
  model.triangle_group.assign(model.triangles.size(), 0);
  return model;
}

CatalogItem proceduralItem(const char* id, const char* name, const char* category, float width,
                           float depth, float height) {
  CatalogItem item;
  item.id = id;
  item.name = name;
  item.category = category;
  item.catalog = kProceduralCatalog;
  item.creator = "cow";
  item.width_cm = width;
  item.depth_cm = depth;
  item.height_cm = height;
  return item;
}

}  // namespace

std::vector<CatalogItem> proceduralItems() {
  return {proceduralItem("cow#baseballBat", "Baseball bat", "Miscellaneous", 84.0f, 7.0f, 7.0f),
          proceduralItem("cow#apple", "Apple", "Kitchen", 8.0f, 8.0f, 7.5f)};
}

std::optional<Model> proceduralModel(const CatalogItem& item) {
  Material material;
  std::optional<Model> model;
  if (item.id == "cow#baseballBat") {
    material.name = "wood";
    material.diffuse = {0.70f, 0.50f, 0.30f};
    model = lathe(item.id, kBatProfile, Axis::kX, material);
  } else if (item.id == "cow#apple") {
    material.name = "apple_skin";
    material.diffuse = {0.70f, 0.08f, 0.06f};
    model = lathe(item.id, kAppleProfile, Axis::kY, material);
  }
  if (model) fitModel(*model, item);
  return model;
}

}  // namespace cow
