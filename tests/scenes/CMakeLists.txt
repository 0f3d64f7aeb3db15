cow_add_test_binary(cow_scenes_tests)
target_link_libraries(cow_scenes_tests PRIVATE cow_scenes)

# Catalog reader and model cache.
target_sources(cow_scenes_tests PRIVATE
  catalog_test.cpp
  java_properties_test.cpp
  model_cache_test.cpp
  obj_model_test.cpp
  zip_archive_test.cpp
)

# Houses: spec, generator, scene building.
target_sources(cow_scenes_tests PRIVATE
  categories_test.cpp
  glb_scene_test.cpp
  house_test.cpp
  house_generator_test.cpp
  polygon_test.cpp
  scene_builder_test.cpp
  sh3d_home_test.cpp
  sh3d_import_test.cpp
)
# sh3d_home_test writes .sh3d files as Sweet Home 3D does (zips).
target_link_libraries(cow_scenes_tests PRIVATE PkgConfig::LIBZIP)
# glb_scene_test writes GLB files of its own making with TinyGLTF.
target_link_libraries(cow_scenes_tests PRIVATE TinyGLTF::TinyGLTF)

# Navmesh and geodesics.
target_sources(cow_scenes_tests PRIVATE
  navmesh_test.cpp
)

# Generated houses end to end (generator + models + navmesh).
target_sources(cow_scenes_tests PRIVATE
  generated_house_test.cpp
)

# Episodes: sampler and datasets.
target_sources(cow_scenes_tests PRIVATE
  episode_sampler_test.cpp
  episodes_test.cpp
)
target_link_libraries(cow_scenes_tests PRIVATE ZLIB::ZLIB)
target_compile_definitions(cow_scenes_tests PRIVATE COW_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data")
