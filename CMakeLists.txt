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
# The Python module (python/), when pybind11 is installed (Debian: pybind11-dev); not in a fuzzing or
# sanitized build, whose runtime an interpreter does not load first.
find_package(Python COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
set(imulab_python_default OFF)
if(pybind11_FOUND AND Python_FOUND AND NOT IMULAB_FUZZ)
  set(imulab_python_default ON)
endif()
option(IMULAB_PYTHON "Build the Python module `imulab` (pybind11)" ${imulab_python_default})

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
# The firmware as an installable Arduino library: build/…/arduino/imulab and imulab-arduino-VERSION.zip
# (`arduino-cli lib install --zip-path`, or the IDE's "Add .ZIP Library"); not part of `all`.
add_custom_target(arduino_library
  COMMAND ${CMAKE_COMMAND} -DLIBRARY_DIR=${PROJECT_SOURCE_DIR}/firmware/arduino/imulab
    -DCORE_INCLUDE_DIR=${PROJECT_SOURCE_DIR}/core/include -DOUT_DIR=${PROJECT_BINARY_DIR}/arduino
    -DZIP=${PROJECT_BINARY_DIR}/imulab-arduino-${PROJECT_VERSION}.zip
    -P ${PROJECT_SOURCE_DIR}/firmware/arduino/stage_library.cmake
  VERBATIM)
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
if(IMULAB_PYTHON)
  add_subdirectory(python)
endif()

# install + export so another project can find_package(imulab) and link imulab::core (Eigen only), or,
# with COMPONENTS host, imulab::io, imulab::pipeline, ... and imulab::host (fmt, nlohmann_json, HDF5,
# Boost, libserialport). Two export sets, so that a core-only project needs none of the host's packages.
include(CMakePackageConfigHelpers)
set(IMULAB_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/imulab)
install(EXPORT imulabCoreTargets NAMESPACE imulab:: DESTINATION ${IMULAB_CMAKE_DIR})
install(EXPORT imulabHostTargets NAMESPACE imulab:: DESTINATION ${IMULAB_CMAKE_DIR})
configure_package_config_file(cmake/imulabConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/imulabConfig.cmake
  INSTALL_DESTINATION ${IMULAB_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/imulabConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/imulabConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/imulabConfigVersion.cmake
  DESTINATION ${IMULAB_CMAKE_DIR})

# `cpack -G DEB` in the build tree: one package with the command, the page (when web/dist is built), the
# headers, the static host libraries and the CMake package. Depends: the shared libraries the command
# links (dpkg-shlibdeps) and Eigen for the headers; the host libraries' own packages are suggested.
set(CPACK_PACKAGE_NAME imulab)
set(CPACK_PACKAGE_VENDOR imulab)
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Test bench for low-cost MEMS IMUs (MPU6050): logging, calibration, orientation filters, dashboard")
set(CPACK_PACKAGE_CONTACT "imulab developers <imulab@invalid>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# Stripped, as Debian ships programs (a RelWithDebInfo tree's debug info made the package 98 MB).
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "libeigen3-dev (>= 3.3)")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "libfmt-dev, nlohmann-json3-dev, libhdf5-dev, libboost-dev, libserialport-dev, libzstd-dev, liblz4-dev, libsqlite3-dev")
include(CPack)
