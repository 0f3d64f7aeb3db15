// A loaded house as the engine sees it: all geometry flattened into one triangle soup in world
// coordinates (metres, Y up), with per-triangle material and instance ids. The render BVH
// (systems/render) and the navmesh (scenes/navmesh) are both built from this; scenes/ knows
// nothing of Embree.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/math.hpp"

namespace cow {

// An RGB8 image. Row 0 is the top of the image (v = 1 in OBJ texture coordinates); texture
// coordinates wrap, so a floor's uv = world position / tile size repeats the tile.
struct Texture {
  std::string name;  // where it came from, for messages
  int32_t width = 0, height = 0;
  std::vector<uint8_t> rgb;  // [Size: height * width * 3]
};

struct Material {
  std::string name;
  Vec3f diffuse{0.8f, 0.8f, 0.8f};  // MTL Kd, linear 0..1; modulates the texture when present
  int32_t texture = -1;             // index into Scene::textures (or Model::textures), -1: none
  float opacity = 1.0f;             // MTL d
};

// Instance ids are what the instance image holds: 0 means the ray hit nothing; every object,
// wall, floor and ceiling of a house has an id >= 1, and Scene::instances[id - 1].id == id.
struct Instance {
  int32_t id = 0;
  std::string category;  // benchmark category ("chair", "Laptop"...), or "wall", "floor",
                         // "ceiling", "door", or "" for furniture outside every category
  std::string item_id;   // catalog item id ("Scopia#chair"), "" for structure
  std::string name;      // human-readable ("Chair", "living room floor")
  int32_t room = -1;     // index into Scene::rooms, -1 when not in a room
  Aabb bounds;           // world-space box of its triangles
};

struct Room {
  std::string type;            // "living", "kitchen", "bedroom", "bathroom", "office", "hallway"...
  std::vector<Vec2f> polygon;  // floor outline, counter-clockwise seen from above, (x, z) metres
  float area = 0;              // square metres
};

struct SceneMesh {
  std::vector<Vec3f> positions;                    // [Size: vertices]
  std::vector<Vec2f> uvs;                          // [Size: vertices]
  std::vector<std::array<uint32_t, 3>> triangles;  // [Size: triangles], indices into positions
  std::vector<int32_t> triangle_material;          // [Size: triangles], index into Scene::materials
  std::vector<int32_t> triangle_instance;          // [Size: triangles], Instance::id (>= 1)
};

struct Scene {
  std::string name;
  SceneMesh mesh;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Instance> instances;
  std::vector<Room> rooms;
  float ceiling_height = 2.6f;  // metres above the floor (y = 0)
  Aabb bounds;
};

// Sets every instance's box and the scene's from the triangles (boxes start empty).
inline void boundInstances(Scene& scene) {
  for (Instance& i : scene.instances) i.bounds = Aabb{};
  scene.bounds = Aabb{};
  const SceneMesh& m = scene.mesh;
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    Instance& inst = scene.instances[static_cast<size_t>(m.triangle_instance[t] - 1)];
    for (uint32_t v : m.triangles[t]) {
      inst.bounds.extend(m.positions[v]);
      scene.bounds.extend(m.positions[v]);
    }
  }
}

}  // namespace cow
