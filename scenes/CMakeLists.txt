# Scene data, Sweet Home 3D catalog and home readers, house generator and import, GLB scenes,
# navmesh and geodesics.
add_library(cow_scenes)
target_include_directories(cow_scenes PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_scenes
  PUBLIC cow_engine
  PRIVATE cow_json cow_image PkgConfig::LIBZIP tinyobjloader::tinyobjloader
          recast::Recast recast::Detour pugixml::pugixml TinyGLTF::TinyGLTF)

# Catalog reader and model cache.
target_sources(cow_scenes PRIVATE
  catalog.cpp
  java_properties.cpp
  model_cache.cpp
  obj_model.cpp
  procedural_models.cpp
  zip_archive.cpp
)

# Houses: spec, generator, scene building.
target_sources(cow_scenes PRIVATE
  categories.cpp
  glb_scene.cpp
  house.cpp
  house_generator.cpp
  polygon.cpp
  scene_builder.cpp
  sh3d_home.cpp
  sh3d_import.cpp
)

# Navmesh and geodesics.
target_sources(cow_scenes PRIVATE
  navmesh.cpp
)

# Episodes: sampler and datasets.
target_sources(cow_scenes PRIVATE
  episode_dataset.cpp
  episodes.cpp
)
target_link_libraries(cow_scenes PRIVATE ZLIB::ZLIB)
