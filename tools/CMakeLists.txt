# The `cow` command, one file per subcommand.
add_executable(cow
  main.cpp
  clip_command.cpp
  common.cpp
  eval_command.cpp
  explore_bench_command.cpp
  localize_bench_command.cpp
  profile_command.cpp
  episodes_command.cpp
  render_command.cpp
  render_map_command.cpp
  report_command.cpp
  scenes_command.cpp
)
target_include_directories(cow PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(cow PRIVATE cow_io cow_run cow_systems cow_scenes cow_image cow_engine CLI11::CLI11
                      opencv_core opencv_imgproc opencv_imgcodecs)
if(COW_MPI)
  target_link_libraries(cow PRIVATE cow_dist)
  target_compile_definitions(cow PRIVATE COW_HAVE_MPI)
endif()
