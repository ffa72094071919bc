cmake_minimum_required(VERSION 3.25)
project(imulab VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(IMULAB_BUILD_TESTS "Build the unit and end-to-end tests" ON)
option(IMULAB_BUILD_BENCH "Build the Google Benchmark programs" ON)
# Off by default: a packager's build with a newer compiler must not stop on a new warning. The presets
# (and so the README's commands and CI) turn it on.
option(IMULAB_WERROR "Treat warnings as errors in the project's own targets" OFF)
# The libFuzzer targets of fuzz/ (scripts/fuzz configures a clang build with it): every library is then
# compiled with the fuzzer's coverage instrumentation, ASan and UBSan.
option(IMULAB_FUZZ "Build the libFuzzer targets (clang only; instruments every library)" OFF)

include(GNUInstallDirs)

# ccache speeds up rebuilds when it is installed; it is never required.
find_program(IMULAB_CCACHE ccache)
if(IMULAB_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${IMULAB_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${IMULAB_CCACHE})
endif()
include(cmake/imulabWarnings.cmake)
if(IMULAB_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Threads REQUIRED)

add_subdirectory(core)
add_subdirectory(host)
add_subdirectory(app)
if(IMULAB_FUZZ)
  add_subdirectory(fuzz)
endif()

if(IMULAB_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(IMULAB_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# install + export so another project can find_package(imulab) and link imulab::core, imulab::io, ...
# (or imulab::host for every host library)
include(CMakePackageConfigHelpers)
install(EXPORT imulabTargets NAMESPACE imulab:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imulab)
configure_package_config_file(cmake/imulabConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/imulabConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imulab)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/imulabConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/imulabConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/imulabConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/imulab)
