#Drift - corrected mapping : the scan matcher(front end) and the SE(2) pose graph solved with
#SuiteSparse CHOLMOD(back end).
add_library(cow_slam pose_graph.cpp scan_matcher.cpp)
    target_include_directories(cow_slam PUBLIC ${CMAKE_SOURCE_DIR})
        target_link_libraries(cow_slam PUBLIC Eigen3::Eigen PRIVATE suitesparse::cholmod cow_engine)
