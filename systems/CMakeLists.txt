# Systems: free functions over the agent table, one per file pair.
add_library(cow_systems)
target_include_directories(cow_systems PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_systems PUBLIC cow_scenes cow_components cow_engine cow_nn cow_slam PRIVATE cow_json embree Eigen3::Eigen TBB::tbb)

# Rendering.
target_sources(cow_systems PRIVATE
  render.cpp
  sensor_noise.cpp
)
# No fused multiply-adds, so that the AVX-512 and the portable pixel kernels round alike and
# give the same images on every x86-64 CPU; sqrt needs no errno (its argument is never < 0).
set_source_files_properties(render.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
# The same for the sensor noise kernels, cloned for AVX-512, AVX2 and the baseline.
set_source_files_properties(sensor_noise.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")

# Actions: act, failure_check, odometry.
target_sources(cow_systems PRIVATE
  act.cpp
  failure_check.cpp
  odometry.cpp
)

# Mapping, and its drift correction.
target_sources(cow_systems PRIVATE
  mapping.cpp
  slam.cpp
)

# Exploration.
target_sources(cow_systems PRIVATE
  policy/astar.cpp
  policy/fbe.cpp
  policy/learned.cpp
)

# Metrics and training rewards.
target_sources(cow_systems PRIVATE
  metrics.cpp
  reward.cpp
)

# Localization.
target_sources(cow_systems PRIVATE
  localize/clip.cpp
  localize/oracle.cpp
)

# CLIP image features as an observation for learned explorers.
target_sources(cow_systems PRIVATE
  clip_features.cpp
)
