# The run layer every driver shares: the world (slots, house cache) and its tick, the houses and
# datasets a run reads, the localizer a config names, and the Evaluator loop.
add_library(cow_run
  benchmark.cpp
  evaluator.cpp
  houses.cpp
  localizer_setup.cpp
  pipeline.cpp
  profile.cpp
  vector_env.cpp
  world.cpp
)
target_include_directories(cow_run PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_run PUBLIC cow_systems cow_scenes cow_engine cow_nn)
