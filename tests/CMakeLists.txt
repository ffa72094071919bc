include(GoogleTest)

# Where the BROAD subset lives (CI has ../shared beside the clone). Tests that need it skip with a
# message naming this path when it is absent.
set(IMULAB_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The project's shared/ folder")
cmake_path(NORMAL_PATH IMULAB_SHARED_DIR)

# The clone's, the binary's and shared/'s paths, compiled into this one object only (support/test_paths.hpp).
add_library(imulab_test_paths STATIC support/test_paths.cpp)
target_compile_definitions(imulab_test_paths PRIVATE
  IMULAB_SHARED_DIR="${IMULAB_SHARED_DIR}"
  IMULAB_BINARY="$<TARGET_FILE:imulab>"
  IMULAB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
imulab_warnings(imulab_test_paths)

# One GoogleTest executable per module, from every *_test.cpp in its folder.
function(imulab_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${dir}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE imulab_test_paths GTest::gtest_main ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  imulab_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${name})
endfunction()

imulab_test_suite(core_tests ${CMAKE_CURRENT_SOURCE_DIR}/core imulab::core)
imulab_test_suite(host_tests ${CMAKE_CURRENT_SOURCE_DIR}/host imulab::host nlohmann_json::nlohmann_json)
if(TARGET host_tests)  # the HDF5 reader's tests write hostile files with the HDF5 library itself
  target_link_libraries(host_tests PRIVATE ${HDF5_C_LIBRARIES})
  target_include_directories(host_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
  # and the ROS 2 bag tests write rosbag2's sqlite3 tables with SQLite itself
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TEST_SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
  target_link_libraries(host_tests PRIVATE PkgConfig::TEST_SQLITE3)
endif()
# Long tests (the 24-hour soak): label long_tests; the release test command runs them, the sanitizer
# run leaves them out.
imulab_test_suite(long_tests ${CMAKE_CURRENT_SOURCE_DIR}/long imulab::core)
imulab_test_suite(app_tests ${CMAKE_CURRENT_SOURCE_DIR}/app imulab::host nlohmann_json::nlohmann_json)
if(TARGET app_tests)
  add_dependencies(app_tests imulab)
  # The dashboard's contract test talks HTTP to `imulab serve` (cpp-httplib's client).
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  target_link_libraries(app_tests PRIVATE PkgConfig::HTTPLIB)
endif()

# The MCAP files `convert` and `filter` write, read by independent readers: @mcap/core and Foxglove's
# ROS 2 message decoder, web/'s devDependencies (`npm ci` in web/, which scripts/setup.sh runs).
find_program(IMULAB_NODE node)
if(IMULAB_NODE)
  add_test(NAME app.mcap_independent_reader
    COMMAND ${IMULAB_NODE} ${PROJECT_SOURCE_DIR}/web/tests/mcap.mjs $<TARGET_FILE:imulab>
            ${CMAKE_CURRENT_BINARY_DIR}/mcap_independent_reader)
  set_tests_properties(app.mcap_independent_reader PROPERTIES LABELS app_tests TIMEOUT 120)
endif()

# The firmware's logic (the Arduino library firmware/arduino/imulab/) against a register-level MPU6050
# fake, the library's layout and its example's AVR build (tests/firmware/CMakeLists.txt).
imulab_test_suite(firmware_tests ${CMAKE_CURRENT_SOURCE_DIR}/firmware imulab::core)
add_subdirectory(firmware)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/cortex_m3/CMakeLists.txt)
  add_subdirectory(cortex_m3)
endif()

# The project's own code is clang-format clean (and, with IMULAB_TIDY, clang-tidy clean).
add_test(NAME lint.clang_format COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-format)
set_tests_properties(lint.clang_format PROPERTIES LABELS lint)
option(IMULAB_TIDY "Run clang-tidy as a test (about two minutes on two cores)" OFF)
if(IMULAB_TIDY)
  add_test(NAME lint.clang_tidy COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-tidy ${PROJECT_BINARY_DIR})
  set_tests_properties(lint.clang_tidy PROPERTIES LABELS lint TIMEOUT 900)
endif()

# Short libFuzzer runs of the fuzz targets (fuzz/; the 10^7-input runs are in docs/formats.md): one
# clang build of them all, the libraries they link compiled once, then each target on its corpus.
find_program(IMULAB_CLANGXX NAMES clang++-14 clang++)
if(IMULAB_CLANGXX)
  add_test(NAME fuzz.build COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz build ${PROJECT_BINARY_DIR}/fuzz)
  set_tests_properties(fuzz.build PROPERTIES LABELS fuzz TIMEOUT 900 FIXTURES_SETUP imulab_fuzz_build)
  foreach(target_runs decoder:100000 csv:5000 text_line:20000 calibration:30000 http_body:50000)
    string(REPLACE ":" ";" target_runs ${target_runs})
    list(GET target_runs 0 target)
    list(GET target_runs 1 runs)
    add_test(NAME fuzz.${target}_smoke
      COMMAND ${PROJECT_SOURCE_DIR}/scripts/fuzz --no-build ${target} ${PROJECT_BINARY_DIR}/fuzz -runs=${runs})
    set_tests_properties(fuzz.${target}_smoke PROPERTIES LABELS fuzz TIMEOUT 300 FIXTURES_REQUIRED imulab_fuzz_build)
  endforeach()
endif()

# The host libraries' boundaries: link closures (no HDF5, Boost or libserialport where they do not
# belong) and includes (only of libraries a library links), from a fresh configure's own graph.
add_test(NAME architecture.link_and_include_boundaries
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/architecture
          -P ${CMAKE_CURRENT_SOURCE_DIR}/architecture/check_architecture.cmake)
set_tests_properties(architecture.link_and_include_boundaries PROPERTIES LABELS lint TIMEOUT 300)

# A packager's plain `cmake -DCMAKE_BUILD_TYPE=Release`: no -Werror by default, so GCC 12's -O3 false
# positives are warnings there.
add_test(NAME packaging.plain_release_build
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/plain_release
          -P ${CMAKE_CURRENT_SOURCE_DIR}/packaging/plain_release_build.cmake)
set_tests_properties(packaging.plain_release_build PROPERTIES LABELS lint TIMEOUT 600)

# The installed project and its .deb, from this build tree (release only: they install and package
# what is built, the sanitizer run's binaries included, and check files, not the sanitized code).
add_test(NAME packaging.downstream_find_package
  COMMAND ${CMAKE_COMMAND} -DBINARY_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/downstream -P ${CMAKE_CURRENT_SOURCE_DIR}/packaging/downstream.cmake)
add_test(NAME packaging.deb
  COMMAND ${CMAKE_COMMAND} -DBINARY_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/deb -P ${CMAKE_CURRENT_SOURCE_DIR}/packaging/deb.cmake)
set_tests_properties(packaging.downstream_find_package packaging.deb PROPERTIES LABELS packaging TIMEOUT 300)
