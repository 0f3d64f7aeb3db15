// Small hand-built scenes for the action systems' tests (act, failure_check, odometry): floor
// rectangles and wall boxes as one triangle soup, with one grey material so they also render.
#pragma once

#include <cstdint>
#include <string>

#include "scenes/scene.hpp"

namespace cow::testing {

class ActionSceneBuilder {
 public:
  ActionSceneBuilder() {
    scene_.materials.push_back(Material{"grey", {0.6f, 0.6f, 0.6f}, -1, 1.0f});
  }

  // Upward-facing rectangle at y = 0, walkable.
  void floor(float x0, float z0, float x1, float z1) {
    const int32_t id = instance("floor");
    quad(id, {x0, 0, z0}, {x0, 0, z1}, {x1, 0, z1}, {x1, 0, z0});
  }
  // A closed box from y = 0 to `height`.
  void wall(float x0, float z0, float x1, float z1, float height = 2.5f) {
    const int32_t id = instance("wall");
    const Vec3f lo{x0, 0, z0}, hi{x1, height, z1};
    const Vec3f c[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, lo.y, hi.z},
                        {lo.x, lo.y, hi.z}, {lo.x, hi.y, lo.z}, {hi.x, hi.y, lo.z},
                        {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
    quad(id, c[0], c[1], c[2], c[3]);
    quad(id, c[4], c[7], c[6], c[5]);
    quad(id, c[0], c[4], c[5], c[1]);
    quad(id, c[3], c[2], c[6], c[7]);
    quad(id, c[0], c[3], c[7], c[4]);
    quad(id, c[1], c[5], c[6], c[2]);
  }
  Scene build() {
    scene_.name = "action-test";
    for (const Vec3f& p : scene_.mesh.positions) scene_.bounds.extend(p);
    return scene_;
  }

 private:
  int32_t instance(const std::string& category) {
    Instance inst;
    inst.id = static_cast<int32_t>(scene_.instances.size()) + 1;
    inst.category = category;
    inst.name = category;
    scene_.instances.push_back(inst);
    return inst.id;
  }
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

// A 6 m x 4 m floor (x in [0, 6], z in [0, 4]) closed by walls outside it; with `divider`, a
// wall across x in [2.95, 3.05] for the whole depth cuts it in two.
inline Scene walledFloor(bool divider) {
  ActionSceneBuilder b;
  b.floor(0, 0, 6, 4);
  b.wall(-0.1f, -0.1f, 6.1f, 0);
  b.wall(-0.1f, 4, 6.1f, 4.1f);
  b.wall(-0.1f, 0, 0, 4);
  b.wall(6, 0, 6.1f, 4);
  if (divider) b.wall(2.95f, 0, 3.05f, 4);
  return b.build();
}

}  // namespace cow::testing
