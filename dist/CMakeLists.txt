# Scale-out: cow eval under mpirun or srun, rank 0 handing out episodes and writing the run.
add_library(cow_dist
  hand_out.cpp
  mpi_peers.cpp
)
target_include_directories(cow_dist PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_dist PUBLIC cow_io cow_engine MPI::MPI_CXX Threads::Threads)
