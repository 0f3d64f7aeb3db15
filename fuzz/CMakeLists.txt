# libFuzzer harnesses, one per reader of outside input: houses, episode datasets, configs with
# their --set overrides, safetensors, images, Sweet Home 3D homes, GLB scenes. Built by clang with
# AddressSanitizer and UndefinedBehaviorSanitizer (COW_BUILD_FUZZERS, see tools/test.sh); each
# runs as a test for COW_FUZZ_SECONDS from its seed corpus in fuzz/corpus/ (new inputs go to the
# build tree).
set(COW_FUZZ_SECONDS 20 CACHE STRING "Seconds each fuzzer runs as a test")
set(COW_FUZZERS house episodes config safetensors image sh3d glb)
set(house_libs cow_scenes)
set(episodes_libs cow_scenes)
set(config_libs cow_engine)
set(safetensors_libs cow_nn)
set(image_libs cow_image opencv_core)
set(sh3d_libs cow_scenes)
set(glb_libs cow_scenes)

foreach(name ${COW_FUZZERS})
  add_executable(${name}_fuzzer ${name}_fuzzer.cpp)
  target_link_libraries(${name}_fuzzer PRIVATE ${${name}_libs})
  target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
  add_test(NAME Fuzz.${name}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:${name}_fuzzer>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_BINARY_DIR}/${name}
                   ${COW_FUZZ_SECONDS})
endforeach()
