# The ECS core: agent table, pipeline, episode stream, RNG, config, errors.
add_library(cow_engine
  log.cpp
  table.cpp
)
target_include_directories(cow_engine PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_engine PUBLIC cow_components nlohmann_json::nlohmann_json TBB::tbb)
