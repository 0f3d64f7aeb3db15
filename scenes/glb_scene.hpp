// Scenes as glTF 2.0 binary files (GLB), both ways, with Debian's TinyGLTF: a built house
// written for Blender or habitat-sim, and a GLB scene read back into the engine's Scene.
//
// Axes and units are the engine's and glTF's alike: metres, Y up, right-handed. Texture
// coordinates are flipped in v (glTF's v = 0 is an image's top row, the engine's v = 1).
//
// What a written file holds: one node per instance (named after it, with its mesh when it has
// triangles), its extras {"instance", "category", "item_id", "room"}; one mesh primitive per
// material of an instance (POSITION, TEXCOORD_0, 32-bit indices); materials as unlit-looking PBR
// (base colour = diffuse and opacity, metallic 0, roughness 1, double-sided), their textures as
// embedded PNG images with repeat wrapping; the scene's extras {"name", "ceiling_height",
// "rooms": [{"type", "polygon": [x0, z0, x1, z1...]}]}.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "scenes/scene.hpp"

namespace cow {

// Writes `scene` to `path` (renamed into place). cow::Error naming the file when it cannot be
// written.
void writeGlb(const Scene& scene, const std::filesystem::path& path);

// HM3D-style object annotations of a scan: `objects` (X.semantic.txt: a first line "HM3D
// Semantic Annotations", then `id,RRGGBB,"category",region` per object) and `mesh`
// (X.semantic.glb: the scene's geometry, each object's triangles painted its colour in the
// vertex colours, COLOR_0).
struct GlbAnnotations {
  std::filesystem::path objects;
  std::filesystem::path mesh;
};

// The annotations beside a scan as HM3D lays them out: for X.basis.glb or X.glb, X.semantic.txt
// and X.semantic.glb in its folder; nullopt when there is no X.semantic.txt.
std::optional<GlbAnnotations> annotationsBeside(const std::filesystem::path& glb);

// Reads a GLB scene: every triangle mesh of the default scene's node tree in world
// coordinates. With annotations, the annotated objects are the instances (id = row order in the
// .semantic.txt, their category from habitatCategoryOf, their name the annotator's category; an
// instance "unannotated" takes what no object paints). Without, nodes whose extras carry an
// "instance" id and "category" (files writeGlb wrote) keep them and the scene's extras give back
// its rooms; any other node with a mesh is an instance of its own, named after the node, without
// a category, and the file is said (once) to have no goals. cow::Error naming the file for a
// missing, truncated or malformed file or annotations (the line), and naming the mesh for an
// accessor that leaves its buffer or an index beyond its vertices.
Scene readGlb(const std::filesystem::path& path,
              const std::optional<GlbAnnotations>& annotations = std::nullopt);

// A GLB file's bytes, read as readGlb reads a file without annotations; `where` names it in errors.
Scene readGlbBytes(std::string_view bytes, const std::string& where);

// The habitat-like category of an annotator's category name ("couch" -> "sofa", "tv" ->
// "tv_monitor", "rug" -> "floor", which the navmesh stands on); "" for none.
std::string habitatCategoryOf(std::string_view raw);

}  // namespace cow
