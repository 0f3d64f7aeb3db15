# The ECS core: agent table, pipeline, episode stream, RNG, config, errors.
add_library(cow_engine
  config.cpp
  data_dir.cpp
  shared_files.cpp
  episode_stream.cpp
  log.cpp
  pipeline.cpp
  rng.cpp
  table.cpp
  threads.cpp
  trace.cpp
)
target_include_directories(cow_engine PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_engine PUBLIC nlohmann_json::nlohmann_json TBB::tbb PRIVATE cow_json)
# The normal sampler must give the same bits on every machine: no fused multiply-add.
set_source_files_properties(rng.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
