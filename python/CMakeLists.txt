# The Python module `cow`: the native core (cow._core, pybind11) next to the pure-Python package
# (python/cow/), both in <build>/python/cow so that PYTHONPATH=<build>/python imports it.
# NO_EXTRAS: no link-time optimization (the engine's libraries are not built for it).
pybind11_add_module(cow_python NO_EXTRAS module.cpp)
set_target_properties(cow_python PROPERTIES OUTPUT_NAME _core
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/cow)
target_include_directories(cow_python PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(cow_python PRIVATE cow_io cow_run nlohmann_json::nlohmann_json)

file(GLOB_RECURSE COW_PYTHON_SOURCES CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}
     ${CMAKE_CURRENT_SOURCE_DIR}/cow/*.py ${CMAKE_CURRENT_SOURCE_DIR}/cow/*.json)
foreach(source ${COW_PYTHON_SOURCES})
  configure_file(${source} ${CMAKE_BINARY_DIR}/python/${source} COPYONLY)
endforeach()

# Installed where Debian's python3 looks: <prefix>/lib/python3.X/dist-packages.
set(COW_PYTHON_INSTALL_DIR
    lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages/cow
    CACHE PATH "Where cmake --install puts the cow package (relative to the prefix)")
install(TARGETS cow_python LIBRARY DESTINATION ${COW_PYTHON_INSTALL_DIR})
foreach(source ${COW_PYTHON_SOURCES})
  get_filename_component(folder ${source} DIRECTORY)
  string(REGEX REPLACE "^cow/?" "" folder "${folder}")
  install(FILES ${source} DESTINATION ${COW_PYTHON_INSTALL_DIR}/${folder})
endforeach()

# The Python tests (pytest with Debian's python3-pytest), one ctest entry per file so that they
# run in parallel with the rest of the suite.
if(COW_BUILD_TESTS)
  file(GLOB COW_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(test ${COW_PYTHON_TESTS})
    get_filename_component(name ${test} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test})
    set_tests_properties(python.${name} PROPERTIES ENVIRONMENT
                         "COW_BUILD_DIR=${CMAKE_BINARY_DIR};COW_BINARY=$<TARGET_FILE:cow>")
  endforeach()
endif()
