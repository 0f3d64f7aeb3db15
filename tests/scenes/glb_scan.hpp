// A scan as HM3D ships them, made from a built house for tests: X.basis.glb (the geometry and
// materials, no instances or categories), X.semantic.glb (the same triangles, each instance's
// painted its own colour in COLOR_0) and X.semantic.txt naming the objects as annotators do.
#pragma once

#include <tiny_gltf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "scenes/glb_scene.hpp"

namespace cow::testing {

// `scene` as dir/scan.basis.glb with its annotations beside it. The semantic mesh lists its
// nodes in the opposite order, so triangles are matched by place, not by order; sofas are
// named "Couch", TVs "tv", furniture of no category "misc, other".
struct Scan {
  std::filesystem::path glb;
  GlbAnnotations annotations;
};

inline Scan writeScan(const Scene& scene, const std::filesystem::path& dir) {
  const std::filesystem::path ours = dir / "ours.glb";
  writeGlb(scene, ours);
  tinygltf::TinyGLTF io;
  tinygltf::Model model;
  std::string err, warn;
  EXPECT_TRUE(io.LoadBinaryFromFile(&model, &err, &warn, ours.string())) << err;
  for (tinygltf::Node& n : model.nodes) n.extras = tinygltf::Value();
  model.scenes[0].extras = tinygltf::Value();
  Scan scan{dir / "scan.basis.glb", {dir / "scan.semantic.txt", dir / "scan.semantic.glb"}};
  EXPECT_TRUE(io.WriteGltfSceneToFile(&model, scan.glb.string(), true, true, false, true));
  // Paint: COLOR_0 of each node's vertices = its instance's colour.
  std::ofstream txt(scan.annotations.objects);
  txt << "HM3D Semantic Annotations\n";
  const auto color = [](int32_t id) { return static_cast<uint32_t>(id) * 2654435761u & 0xFFFFFF; };
  for (const Instance& i : scene.instances) {
    const std::string raw = i.category == "sofa"         ? "Couch"
                            : i.category == "tv_monitor" ? "tv"
                            : i.category.empty()         ? "misc, other"
                                                         : i.category;
    char hex[8];
    std::snprintf(hex, sizeof hex, "%06X", color(i.id));
    txt << i.id << "," << hex << ",\"" << raw << "\"," << (i.room < 0 ? 0 : i.room) << "\n";
  }
  txt.close();
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    if (model.nodes[n].mesh < 0) continue;
    tinygltf::Mesh& mesh = model.meshes[static_cast<size_t>(model.nodes[n].mesh)];
    const uint32_t c = color(static_cast<int32_t>(n) + 1);
    for (tinygltf::Primitive& prim : mesh.primitives) {
      const size_t count = model.accessors[static_cast<size_t>(prim.attributes["POSITION"])].count;
      std::vector<float> rgb;
      for (size_t v = 0; v < count; ++v)
        rgb.insert(rgb.end(),
                   {static_cast<float>(c >> 16) / 255, static_cast<float>(c >> 8 & 255) / 255,
                    static_cast<float>(c & 255) / 255});
      std::vector<unsigned char>& data = model.buffers[0].data;
      tinygltf::BufferView view;
      view.buffer = 0;
      view.byteOffset = data.size();
      view.byteLength = rgb.size() * 4;
      data.resize(data.size() + rgb.size() * 4);
      std::memcpy(data.data() + view.byteOffset, rgb.data(), rgb.size() * 4);
      model.bufferViews.push_back(view);
      tinygltf::Accessor a;
      a.bufferView = static_cast<int>(model.bufferViews.size()) - 1;
      a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
      a.type = TINYGLTF_TYPE_VEC3;
      a.count = count;
      model.accessors.push_back(a);
      prim.attributes["COLOR_0"] = static_cast<int>(model.accessors.size()) - 1;
    }
  }
  std::reverse(model.scenes[0].nodes.begin(), model.scenes[0].nodes.end());
  EXPECT_TRUE(
      io.WriteGltfSceneToFile(&model, scan.annotations.mesh.string(), true, true, false, true));
  return scan;
}

}  // namespace cow::testing
