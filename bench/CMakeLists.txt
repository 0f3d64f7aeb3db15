# Benchmarks print machine-readable results (JSON lines); they are not tests.

# The generated house the benchmarks run on.
add_library(cow_bench_scenes STATIC bench_scene.cpp)
target_include_directories(cow_bench_scenes PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_bench_scenes PUBLIC cow_scenes cow_systems)

# Rendering.
add_executable(bench_render render.cpp)
target_link_libraries(bench_render PRIVATE cow_bench_scenes cow_systems TBB::tbb)

# Catalog model loading, cold against warm cache.
# Sweet Home 3D homes: import time, and render throughput on imported against generated houses.
add_executable(bench_import import.cpp)
target_link_libraries(bench_import PRIVATE cow_bench_scenes cow_systems)

add_executable(bench_catalog catalog.cpp)
target_link_libraries(bench_catalog PRIVATE cow_scenes)
target_include_directories(bench_catalog PRIVATE ${CMAKE_SOURCE_DIR})

# The batched ObjectNav loop end to end.
add_executable(bench_eval eval.cpp)
target_link_libraries(bench_eval PRIVATE cow_bench_scenes cow_io cow_run)

# Drift-corrected mapping: trajectory error, Success / SPL by odometry, and its cost.
add_executable(bench_slam slam.cpp)
target_link_libraries(bench_slam PRIVATE cow_bench_scenes cow_io cow_run)

# CLIP encoders: images/s, raw GEMM GFLOP/s, Grad-CAM over forward, texts/s.
add_executable(bench_clip clip.cpp)
target_link_libraries(bench_clip PRIVATE cow_nn)
target_include_directories(bench_clip PRIVATE ${CMAKE_SOURCE_DIR})

# The learned explorer's act() per slot against FBE's.
add_executable(bench_explorer explorer.cpp)
target_link_libraries(bench_explorer PRIVATE cow_bench_scenes cow_run)

# MPI scale-out: rank 0's hand-out capacity with no-op workers (bench/mpi_eval.py runs it).
if(COW_MPI)
  add_executable(bench_hand_out hand_out.cpp)
  target_link_libraries(bench_hand_out PRIVATE cow_dist)
endif()
