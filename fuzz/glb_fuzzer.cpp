// GLB scenes (glTF 2.0 binary): a file is read or refused with one cow::Error; an accepted one
// gives a scene whose triangles name existing vertices, materials and instances, and whose
// positions are finite.
#include <cmath>

#include "fuzz/fuzz_input.hpp"
#include "scenes/glb_scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  fuzz::refusedCleanly([&] {
    const Scene scene = readGlbBytes(fuzz::asText(data, size), "scene.glb");
    const SceneMesh& m = scene.mesh;
    fuzz::require(m.uvs.size() == m.positions.size(), "uvs and positions differ in count");
    fuzz::require(m.triangle_material.size() == m.triangles.size() &&
                      m.triangle_instance.size() == m.triangles.size(),
                  "per-triangle columns differ in length");
    for (const Vec3f& p : m.positions)
      fuzz::require(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z),
                    "a non-finite position");
    for (size_t t = 0; t < m.triangles.size(); ++t) {
      for (uint32_t v : m.triangles[t])
        fuzz::require(v < m.positions.size(), "a vertex past the end");
      fuzz::require(m.triangle_material[t] >= 0 &&
                        static_cast<size_t>(m.triangle_material[t]) < scene.materials.size(),
                    "a material that does not exist");
      fuzz::require(m.triangle_instance[t] >= 1 &&
                        static_cast<size_t>(m.triangle_instance[t]) <= scene.instances.size(),
                    "an instance that does not exist");
    }
    for (size_t i = 0; i < scene.instances.size(); ++i)
      fuzz::require(scene.instances[i].id == static_cast<int32_t>(i) + 1, "instance ids not 1..N");
    for (const Material& mat : scene.materials)
      fuzz::require(mat.texture < static_cast<int32_t>(scene.textures.size()),
                    "a texture that does not exist");
  });
  return 0;
}
