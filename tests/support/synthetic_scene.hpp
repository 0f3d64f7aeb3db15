// Hand-built scenes for tests: floor rectangles, boxes, walls and ceilings as one triangle soup
// with per-triangle instances, the shape scenes/scene_builder produces.
#pragma once

#include <cstdint>
#include <string>

#include "scenes/scene.hpp"

namespace cow::testing {

// Synthetic houses for tests: floor quads, wall boxes and ceilings as one triangle soup, as the
// house generator would hand them over.
class SyntheticSceneBuilder {
 public:
  // One grey material, so the scenes also render.
  SyntheticSceneBuilder() {
    scene_.materials.push_back(Material{"grey", {0.6f, 0.6f, 0.6f}, -1, 1.0f});
  }

  int32_t instance(const std::string& category) {
    Instance inst;
    inst.id = static_cast<int32_t>(scene_.instances.size()) + 1;
    inst.category = category;
    inst.name = category;
    scene_.instances.push_back(inst);
    return inst.id;
  }
  // Upward-facing rectangle at height y.
  void floor(float x0, float z0, float x1, float z1, float y = 0) {
    const int32_t id = instance("floor");
    quad(id, {x0, y, z0}, {x0, y, z1}, {x1, y, z1}, {x1, y, z0});
  }
  // Downward-facing rectangle, as a ceiling seen from the room.
  void ceiling(float x0, float z0, float x1, float z1, float y, const std::string& category) {
    const int32_t id = instance(category);
    quad(id, {x0, y, z0}, {x1, y, z0}, {x1, y, z1}, {x0, y, z1});
  }
  void box(const std::string& category, Vec3f lo, Vec3f hi) {
    const int32_t id = instance(category);
    const Vec3f c[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, lo.y, hi.z},
                        {lo.x, lo.y, hi.z}, {lo.x, hi.y, lo.z}, {hi.x, hi.y, lo.z},
                        {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
    quad(id, c[0], c[1], c[2], c[3]);  // bottom
    quad(id, c[4], c[7], c[6], c[5]);  // top
    quad(id, c[0], c[4], c[5], c[1]);  // -z
    quad(id, c[3], c[2], c[6], c[7]);  // +z
    quad(id, c[0], c[3], c[7], c[4]);  // -x
    quad(id, c[1], c[5], c[6], c[2]);  // +x
  }
  // An instance with a box but no triangles: a goal the navmesh does not see as an obstacle.
  int32_t marker(const std::string& category, Vec3f lo, Vec3f hi) {
    const int32_t id = instance(category);
    scene_.instances.back().bounds.extend(lo);
    scene_.instances.back().bounds.extend(hi);
    return id;
  }
  void wall(float x0, float z0, float x1, float z1, float height = 2.5f) {
    box("wall", {x0, 0, z0}, {x1, height, z1});
  }
  void room(float x0, float z0, float x1, float z1) {
    Room r;
    r.type = "living";
    r.polygon = {{x0, z0}, {x1, z0}, {x1, z1}, {x0, z1}};
    r.area = (x1 - x0) * (z1 - z0);
    scene_.rooms.push_back(r);
  }
  // The scene, with its bounds and every instance's bounds taken from its triangles.
  Scene build(const std::string& name = "synthetic") {
    scene_.name = name;
    for (size_t t = 0; t < scene_.mesh.triangles.size(); ++t) {
      Instance& inst = scene_.instances[static_cast<size_t>(scene_.mesh.triangle_instance[t] - 1)];
      for (uint32_t v : scene_.mesh.triangles[t]) {
        inst.bounds.extend(scene_.mesh.positions[v]);
        scene_.bounds.extend(scene_.mesh.positions[v]);
      }
    }
    return scene_;
  }

 private:
  void quad(int32_t id, Vec3f a, Vec3f b, Vec3f c, Vec3f d) {
    const auto base = static_cast<uint32_t>(scene_.mesh.positions.size());
    for (const Vec3f& p : {a, b, c, d}) {
      scene_.mesh.positions.push_back(p);
      scene_.mesh.uvs.push_back({});
    }
    scene_.mesh.triangles.push_back({base, base + 1, base + 2});
    scene_.mesh.triangles.push_back({base, base + 2, base + 3});
    for (int i = 0; i < 2; ++i) {
      scene_.mesh.triangle_material.push_back(0);
      scene_.mesh.triangle_instance.push_back(id);
    }
  }
  Scene scene_;
};

}  // namespace cow::testing
