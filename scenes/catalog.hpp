// Sweet Home 3D furniture catalogs: the .sh3f zips of Debian's `sweethome3d-furniture` and the
// default catalog inside `sweethome3d.jar`, read without Java. Items keep the catalog's own
// values (centimetres); models are fitted to the item's size and returned in metres.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "scenes/scene.hpp"

namespace cow {

struct CatalogItem {
  std::string id;        // "Scopia#chair", unique across catalogs
  std::string name;      // "Chair"
  std::string category;  // the catalog's own category ("Living room", "Kitchen"...)
  std::string catalog;   // file it came from: "Scopia.sh3f", "sweethome3d.jar"
  std::string model;     // path of the OBJ inside the zip, no leading '/'
  std::string creator;
  float width_cm = 0, depth_cm = 0, height_cm = 0;                 // X, Z, Y after modelRotation
  float elevation_cm = 0;                                          // bottom above the floor
  std::array<float, 9> model_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major, v' = M v
  int32_t door_or_window = 0;
  int32_t movable = 1;
};

// A model fitted to its item: metres, rotated by modelRotation, scaled to width x height x
// depth, centred on X and Z, bottom at y = 0 (the placement adds elevation). Front faces +Z.
struct Model {
  std::string item_id;
  std::vector<Vec3f> positions;                    // [Size: vertices]
  std::vector<Vec2f> uvs;                          // [Size: vertices], (0,0) where the OBJ has none
  std::vector<std::array<uint32_t, 3>> triangles;  // [Size: triangles]
  std::vector<int32_t> triangle_material;          // [Size: triangles], into materials
  std::vector<int32_t> triangle_group;             // [Size: triangles], into group_names
  std::vector<std::string> group_names;            // OBJ `o`/`g` names, for sub-mesh instances
  std::vector<Material> materials;                 // Material::texture indexes textures
  std::vector<Texture> textures;
};

// Where the catalogs live; the defaults are where the setup script puts them.
struct CatalogPaths {
  std::filesystem::path furniture_dir = "/usr/share/sweethome3d/furniture";  // *.sh3f
  std::filesystem::path application_jar;  // sweethome3d.jar; empty: the cache's copy
  std::filesystem::path cache_dir;        // binary model cache; empty: <cow cache>/models
};

// The cow cache directory: $COW_CACHE, else $XDG_CACHE_HOME/cow, else ~/.cache/cow.
std::filesystem::path cowCacheDir();
// Where the setup script unpacks sweethome3d.jar: <cow cache>/sweethome3d/usr/share/sweethome3d.
std::filesystem::path defaultApplicationJar();

class Catalog {
 public:
  // Reads every catalog's properties file (not the models). Throws cow::Error naming the file
  // when the furniture package or the application jar is missing or unreadable.
  static Catalog open(const CatalogPaths& paths = {});
  ~Catalog();
  Catalog(Catalog&&) noexcept;
  Catalog& operator=(Catalog&&) noexcept;

  const std::vector<CatalogItem>& items() const;
  // The paths it was opened with, defaults filled in (the jar's copy, the model cache).
  const CatalogPaths& paths() const;
  const CatalogItem* find(std::string_view id) const;  // nullptr if absent

  // Loads and fits one item's model through the binary cache (converted once, keyed by the
  // package version and the converter version). Returns nullptr, after one warning on stderr
  // naming the item, when the model fails to parse.
  std::shared_ptr<const Model> model(std::string_view id) const;

  // Default floor/wall textures of sweethome3d.jar with their real tile size in metres.
  struct TileTexture {
    std::string id, name, category;  // category: "Floor", "Wall", "Sky"...
    float width_m = 0, height_m = 0;
    std::shared_ptr<const Texture> image;  // loaded on first use
  };
  const std::vector<TileTexture>& textures() const;
  std::shared_ptr<const Texture> texture(std::string_view id) const;  // nullptr if absent

 private:
  struct Impl;
  explicit Catalog(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace cow
