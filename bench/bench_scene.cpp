#include "bench/bench_scene.hpp"

#include <cmath>
#include <cstdint>
#include <string>

namespace cow::bench {
namespace {

inline constexpr int kRoomsX = 4, kRoomsZ = 3;
inline constexpr float kRoomW = 5.0f, kRoomD = 4.0f, kHeight = 2.6f;
inline constexpr float kWall = 0.1f, kDoor = 1.0f;
inline constexpr float kClear = 1.3f;  // furniture keeps this far from a room's centre

// SplitMix64: small, fast and the same on every platform, unlike <random>'s distributions.
struct Rng {
  uint64_t state;
  uint64_t next() {
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  float uniform(float lo, float hi) {
    return lo + (hi - lo) * static_cast<float>(next() >> 40) * (1.0f / 16777216.0f);
  }
};

Texture makeTexture(const std::string& name, int size, int kind) {
  Texture t;
  t.name = name;
  t.width = t.height = size;
  t.rgb.resize(static_cast<size_t>(size) * size * 3);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      uint8_t* p = &t.rgb[(static_cast<size_t>(y) * size + x) * 3];
      int v;
      if (kind == 0)
        v = ((x / 8 + y / 8) & 1) ? 230 : 90;  // checker tiles
      else if (kind == 1)
        v = 150 + static_cast<int>(60 * std::sin(x * 0.3f + 0.05f * y * y));  // grain
      else
        v = (x / 16) % 2 ? 210 : 170;  // stripes
      p[0] = static_cast<uint8_t>(v);
      p[1] = static_cast<uint8_t>(v * 0.9f);
      p[2] = static_cast<uint8_t>(v * 0.75f);
    }
  }
  return t;
}

struct Builder {
  Scene& scene;
  int32_t addInstance(const std::string& category, const std::string& name, int32_t room) {
    Instance inst;
    inst.id = static_cast<int32_t>(scene.instances.size()) + 1;
    inst.category = category;
    inst.name = name;
    inst.room = room;
    scene.instances.push_back(inst);
    return inst.id;
  }
  uint32_t vertex(Vec3f p, Vec2f uv, int32_t instance) {
    scene.mesh.positions.push_back(p);
    scene.mesh.uvs.push_back(uv);
    scene.instances[instance - 1].bounds.extend(p);
    scene.bounds.extend(p);
    return static_cast<uint32_t>(scene.mesh.positions.size() - 1);
  }
  void triangle(uint32_t a, uint32_t b, uint32_t c, int32_t material, int32_t instance) {
    scene.mesh.triangles.push_back({a, b, c});
    scene.mesh.triangle_material.push_back(material);
    scene.mesh.triangle_instance.push_back(instance);
  }
  // Axis-aligned box, planar uv of 0.5 m per texture repeat on each face.
  void box(Vec3f lo, Vec3f hi, int32_t material, int32_t instance) {
    for (int axis = 0; axis < 3; ++axis) {
      for (int side = 0; side < 2; ++side) {
        const int a = (axis + 1) % 3, b = (axis + 2) % 3;
        Vec3f q[4];
        const float ua[4] = {0, 1, 1, 0}, ub[4] = {0, 0, 1, 1};
        uint32_t idx[4];
        for (int k = 0; k < 4; ++k) {
          float c[3];
          c[axis] = side ? (&hi.x)[axis] : (&lo.x)[axis];
          c[a] = ua[k] ? (&hi.x)[a] : (&lo.x)[a];
          c[b] = ub[k] ? (&hi.x)[b] : (&lo.x)[b];
          q[k] = {c[0], c[1], c[2]};
          idx[k] = vertex(q[k], {c[a] * 2.0f, c[b] * 2.0f}, instance);
        }
        triangle(idx[0], idx[1], idx[2], material, instance);
        triangle(idx[0], idx[2], idx[3], material, instance);
      }
    }
  }
  void sphere(Vec3f centre, float radius, int slices, int stacks, int32_t material,
              int32_t instance) {
    const uint32_t first = static_cast<uint32_t>(scene.mesh.positions.size());
    for (int i = 0; i <= stacks; ++i) {
      const float theta = kPi * static_cast<float>(i) / stacks;
      for (int j = 0; j <= slices; ++j) {
        const float phi = 2.0f * kPi * static_cast<float>(j) / slices;
        const Vec3f d{std::sin(theta) * std::cos(phi), std::cos(theta),
                      std::sin(theta) * std::sin(phi)};
        vertex(centre + d * radius,
               {static_cast<float>(j) / slices * 4.0f, static_cast<float>(i) / stacks * 2.0f},
               instance);
      }
    }
    for (int i = 0; i < stacks; ++i) {
      for (int j = 0; j < slices; ++j) {
        const uint32_t a = first + i * (slices + 1) + j, b = a + slices + 1;
        triangle(a, b, a + 1, material, instance);
        triangle(a + 1, b, b + 1, material, instance);
      }
    }
  }
};

Vec2f roomCentre(int rx, int rz) {
  return {(rx + 0.5f) * kRoomW, (rz + 0.5f) * kRoomD};
}

}  // namespace

Scene benchScene() {
  Scene scene;
  scene.name = "bench-house";
  scene.ceiling_height = kHeight;
  scene.textures = {makeTexture("checker", 64, 0), makeTexture("grain", 128, 1),
                    makeTexture("stripes", 256, 2)};
  auto material = [&](const char* name, Vec3f kd, int32_t texture) {
    scene.materials.push_back(Material{name, kd, texture, 1.0f});
    return static_cast<int32_t>(scene.materials.size() - 1);
  };
  const int32_t floor_m = material("floor", {0.9f, 0.85f, 0.8f}, 0);
  const int32_t wall_m = material("wall", {0.85f, 0.85f, 0.9f}, 2);
  const int32_t ceiling_m = material("ceiling", {0.95f, 0.95f, 0.95f}, -1);
  const int32_t furniture[6] = {
      material("wood", {0.8f, 0.55f, 0.3f}, 1),  material("red", {0.8f, 0.15f, 0.1f}, -1),
      material("blue", {0.15f, 0.3f, 0.8f}, -1), material("fabric", {0.5f, 0.8f, 0.4f}, 0),
      material("metal", {0.7f, 0.7f, 0.7f}, -1), material("oak", {0.9f, 0.7f, 0.5f}, 1)};

  Builder b{scene};
  Rng rng{12345};
  for (int rz = 0; rz < kRoomsZ; ++rz) {
    for (int rx = 0; rx < kRoomsX; ++rx) {
      const int32_t room = static_cast<int32_t>(scene.rooms.size());
      const float x0 = rx * kRoomW, z0 = rz * kRoomD, x1 = x0 + kRoomW, z1 = z0 + kRoomD;
      Room r;
      r.type = "room";
      r.polygon = {{x0, z0}, {x0, z1}, {x1, z1}, {x1, z0}};
      r.area = kRoomW * kRoomD;
      scene.rooms.push_back(r);
      b.box({x0, -0.05f, z0}, {x1, 0.0f, z1}, floor_m, b.addInstance("floor", "floor", room));
      b.box({x0, kHeight, z0}, {x1, kHeight + 0.05f, z1}, ceiling_m,
            b.addInstance("ceiling", "ceiling", room));
      int n_spheres = 0, n_boxes = 0;
      while (n_spheres < 11 || n_boxes < 12) {
        const float cx = rng.uniform(x0 + 0.4f, x1 - 0.4f), cz = rng.uniform(z0 + 0.4f, z1 - 0.4f);
        const Vec2f c = roomCentre(rx, rz);
        if (std::hypot(cx - c.x, cz - c.y) < kClear) continue;
        const int32_t m = furniture[rng.next() % 6];
        if (n_boxes < 12) {
          const float sx = rng.uniform(0.15f, 0.6f), sz = rng.uniform(0.15f, 0.6f);
          const float h = rng.uniform(0.3f, 2.0f);
          b.box({cx - sx, 0.0f, cz - sz}, {cx + sx, h, cz + sz}, m,
                b.addInstance("box", "box " + std::to_string(n_boxes), room));
          ++n_boxes;
        } else {
          const float radius = rng.uniform(0.12f, 0.4f);
          b.sphere({cx, rng.uniform(radius, 1.6f), cz}, radius, 48, 24, m,
                   b.addInstance("ball", "ball " + std::to_string(n_spheres), room));
          ++n_spheres;
        }
      }
    }
  }
  // Walls: the outer ones closed, every inner one with a doorway in its middle.
  for (int i = 0; i <= kRoomsX; ++i) {
    const float x = i * kRoomW;
    for (int rz = 0; rz < kRoomsZ; ++rz) {
      const float z0 = rz * kRoomD, z1 = z0 + kRoomD, zm = 0.5f * (z0 + z1);
      const int32_t id = b.addInstance("wall", "wall", -1);
      if (i == 0 || i == kRoomsX) {
        b.box({x - kWall, 0, z0}, {x + kWall, kHeight, z1}, wall_m, id);
      } else {
        b.box({x - kWall, 0, z0}, {x + kWall, kHeight, zm - 0.5f * kDoor}, wall_m, id);
        b.box({x - kWall, 0, zm + 0.5f * kDoor}, {x + kWall, kHeight, z1}, wall_m, id);
      }
    }
  }
  for (int k = 0; k <= kRoomsZ; ++k) {
    const float z = k * kRoomD;
    for (int rx = 0; rx < kRoomsX; ++rx) {
      const float x0 = rx * kRoomW, x1 = x0 + kRoomW, xm = 0.5f * (x0 + x1);
      const int32_t id = b.addInstance("wall", "wall", -1);
      if (k == 0 || k == kRoomsZ) {
        b.box({x0, 0, z - kWall}, {x1, kHeight, z + kWall}, wall_m, id);
      } else {
        b.box({x0, 0, z - kWall}, {xm - 0.5f * kDoor, kHeight, z + kWall}, wall_m, id);
        b.box({xm + 0.5f * kDoor, 0, z - kWall}, {x1, kHeight, z + kWall}, wall_m, id);
      }
    }
  }
  return scene;
}

std::vector<Pose> benchPoses(int32_t count, uint64_t seed) {
  Rng rng{seed};
  std::vector<Pose> poses(static_cast<size_t>(count));
  for (Pose& p : poses) {
    const int rx = static_cast<int>(rng.next() % kRoomsX),
              rz = static_cast<int>(rng.next() % kRoomsZ);
    const Vec2f c = roomCentre(rx, rz);
    p.position = {c.x + rng.uniform(-0.8f, 0.8f), 0.0f, c.y + rng.uniform(-0.8f, 0.8f)};
    p.yaw = rng.uniform(-kPi, kPi);
  }
  return poses;
}

}  // namespace cow::bench
