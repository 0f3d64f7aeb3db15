cmake_minimum_required(VERSION 3.25)
project(cow VERSION 0.1.0 LANGUAGES CXX)

option(COW_BUILD_TESTS "Build the GoogleTest suite" ON)
option(COW_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(COW_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(COW_WITH_PYTHON "Build the Python binding (not yet available)" OFF)
option(COW_WITH_MPI "Build multi-process evaluation (not yet available)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

add_compile_options(-Wall -Wextra)
if(COW_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(TBB REQUIRED)
find_package(embree 3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
# libzip's CMake config insists on its command-line tools being installed; pkg-config does not.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
find_package(tinyobjloader REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)

# Recast/Detour ship no CMake config in Debian: import the shared libraries by hand.
find_path(RECAST_INCLUDE_DIR Recast.h PATH_SUFFIXES recastnavigation REQUIRED)
foreach(lib Recast Detour)
  find_library(${lib}_LIBRARY ${lib} REQUIRED)
  add_library(recast::${lib} UNKNOWN IMPORTED)
  set_target_properties(recast::${lib} PROPERTIES IMPORTED_LOCATION ${${lib}_LIBRARY}
                        INTERFACE_INCLUDE_DIRECTORIES ${RECAST_INCLUDE_DIR})
endforeach()

# The data folder (category table, CLIP vocabulary...) is found next to the sources when run
# from a build tree, next to the binary when installed.
add_compile_definitions(COW_SOURCE_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

add_subdirectory(engine)
add_subdirectory(json)
add_subdirectory(components)
add_subdirectory(nn)
add_subdirectory(video)
add_subdirectory(scenes)
add_subdirectory(systems)
add_subdirectory(run)
add_subdirectory(io)
add_subdirectory(tools)

if(COW_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(COW_BUILD_BENCH)
  add_subdirectory(bench)
endif()
