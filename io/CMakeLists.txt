# What a run writes: episode results (episodes.jsonl), summaries (summary.json, summary.md), the
# HTML report, episode videos and trajectories; and cow eval's run itself (evaluation.*, sweep.* for several), which writes them.
add_library(cow_io
  episodes.cpp
  evaluation.cpp
  html.cpp
  prepared_run.cpp
  profile.cpp
  profile_report.cpp
  report.cpp
  run_folder.cpp
  summary.cpp
  sweep.cpp
  trajectory.cpp
  video.cpp
)
target_include_directories(cow_io PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_io PUBLIC cow_run cow_video PRIVATE cow_json nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc
                      opencv_core TBB::tbb)
