cow_add_test_binary(cow_systems_tests)
target_link_libraries(cow_systems_tests PRIVATE cow_systems)

# Rendering.
target_sources(cow_systems_tests PRIVATE
  render_test.cpp
)

# The renderer on generated houses.
target_sources(cow_systems_tests PRIVATE
  render_house_test.cpp
)

# Actions: act, failure_check, odometry.
target_sources(cow_systems_tests PRIVATE
)

# Mapping.
target_sources(cow_systems_tests PRIVATE
)

# Exploration.
target_sources(cow_systems_tests PRIVATE
)

# Metrics.
target_sources(cow_systems_tests PRIVATE
)

# Localization.
target_sources(cow_systems_tests PRIVATE
  localize/oracle_test.cpp
)
