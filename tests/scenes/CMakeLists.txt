cow_add_test_binary(cow_scenes_tests)
target_link_libraries(cow_scenes_tests PRIVATE cow_scenes)

# Catalog reader and model cache.
target_sources(cow_scenes_tests PRIVATE
  catalog_test.cpp
)

# Houses: spec, generator, scene building.
target_sources(cow_scenes_tests PRIVATE
)

# Navmesh and geodesics.
target_sources(cow_scenes_tests PRIVATE
)
