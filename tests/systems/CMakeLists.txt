cow_add_test_binary(cow_systems_tests)
target_link_libraries(cow_systems_tests PRIVATE cow_systems)
target_compile_definitions(cow_systems_tests PRIVATE
                           COW_CLIP_FIXTURES="${CMAKE_SOURCE_DIR}/tests/data/clip")

# Rendering.
target_sources(cow_systems_tests PRIVATE
  render_test.cpp
)

# Sensor noise.
target_sources(cow_systems_tests PRIVATE
  sensor_noise_test.cpp
)

# The renderer on generated houses.
target_sources(cow_systems_tests PRIVATE
  render_house_test.cpp
)

# Actions: act, failure_check, odometry.
target_sources(cow_systems_tests PRIVATE
  act_test.cpp
  failure_check_test.cpp
  odometry_test.cpp
)

# Mapping, and its drift correction.
target_sources(cow_systems_tests PRIVATE
  mapping_test.cpp
  slam_test.cpp
)

# Exploration.
target_sources(cow_systems_tests PRIVATE
  policy/astar_test.cpp
  policy/fbe_test.cpp
  policy/learned_test.cpp
)

# Metrics and training rewards.
target_sources(cow_systems_tests PRIVATE
  metrics_test.cpp
  reward_test.cpp
)

# Localization.
target_sources(cow_systems_tests PRIVATE
  localize/clip_test.cpp
  localize/oracle_test.cpp
)

# Episode sampling.
target_sources(cow_systems_tests PRIVATE
  episode_sampling_test.cpp
)
