# The `cow` command, one file per subcommand.
add_executable(cow
  main.cpp
)
target_link_libraries(cow PRIVATE cow_systems cow_scenes cow_engine CLI11::CLI11)
