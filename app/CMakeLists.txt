# The `imulab` command: its verbs in two libraries, so that what needs no device links no serial code.
#   imulab_verbs       every verb that reads or writes files (info, convert, simulate, filter, eval,
#                      navigate, calibrate, ...): the pipeline, no Boost, no libserialport
#   imulab_live_verbs  the verbs that talk to a device or a browser: record, ports, serve
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

set(verb_dir ${CMAKE_CURRENT_SOURCE_DIR}/src)
add_library(imulab_verbs STATIC
  ${verb_dir}/input_options.cpp ${verb_dir}/cmd_info.cpp ${verb_dir}/cmd_convert.cpp
  ${verb_dir}/cmd_simulate.cpp ${verb_dir}/cmd_estimators.cpp ${verb_dir}/cmd_filter.cpp
  ${verb_dir}/cmd_eval.cpp ${verb_dir}/cmd_navigate.cpp ${verb_dir}/cmd_calibrate.cpp
  ${verb_dir}/cmd_tilt_test.cpp ${verb_dir}/cmd_allan.cpp)
target_include_directories(imulab_verbs PUBLIC ${verb_dir})
target_link_libraries(imulab_verbs
  PUBLIC CLI11::CLI11 imulab::io
  PRIVATE imulab::hdf5 imulab::estimators imulab::sim imulab::calib imulab::analysis imulab::pipeline
          nlohmann_json::nlohmann_json fmt::fmt)
imulab_warnings(imulab_verbs)

file(GLOB serve_sources CONFIGURE_DEPENDS ${verb_dir}/serve/*.cpp)
add_library(imulab_live_verbs STATIC
  ${verb_dir}/cmd_record.cpp ${verb_dir}/cmd_ports.cpp ${verb_dir}/cmd_serve.cpp ${serve_sources})
target_link_libraries(imulab_live_verbs
  PUBLIC imulab_verbs
  PRIVATE imulab::live imulab::pipeline imulab::hdf5 imulab::estimators imulab::sim imulab::calib
          PkgConfig::HTTPLIB nlohmann_json::nlohmann_json fmt::fmt)
# Where the built page lives (web/dist, made by scripts/setup.sh; `imulab serve --web DIR` overrides).
# On the one file that reads it, so that the other files compile alike in any clone (ccache).
# An installed command finds the page installed beside it first (IMULAB_INSTALLED_WEB_DIR, relative to
# its own folder).
cmake_path(RELATIVE_PATH CMAKE_INSTALL_FULL_DATADIR BASE_DIRECTORY ${CMAKE_INSTALL_FULL_BINDIR}
  OUTPUT_VARIABLE installed_web_dir)
set_source_files_properties(${verb_dir}/cmd_serve.cpp PROPERTIES
  COMPILE_DEFINITIONS "IMULAB_WEB_DIR=\"${PROJECT_SOURCE_DIR}/web/dist\";IMULAB_INSTALLED_WEB_DIR=\"${installed_web_dir}/imulab/web\"")
imulab_warnings(imulab_live_verbs)

add_executable(imulab ${verb_dir}/main.cpp)
target_link_libraries(imulab PRIVATE imulab_verbs imulab_live_verbs fmt::fmt)
imulab_warnings(imulab)
install(TARGETS imulab)
# The page, when it has been built (scripts/setup.sh builds web/dist).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/dist/ DESTINATION ${CMAKE_INSTALL_DATADIR}/imulab/web OPTIONAL)
