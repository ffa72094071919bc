# The `imulab` command.
file(GLOB IMULAB_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_executable(imulab ${IMULAB_APP_SOURCES})
target_link_libraries(imulab PRIVATE imulab::host CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
imulab_warnings(imulab)
install(TARGETS imulab EXPORT imulabTargets)
# The dashboard's HTTP server (Debian's libcpp-httplib-dev, compiled library, found by pkg-config) and
# where the built page lives (web/dist, made by scripts/setup.sh; `imulab serve --web DIR` overrides).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
target_link_libraries(imulab PRIVATE PkgConfig::HTTPLIB)
target_compile_definitions(imulab PRIVATE IMULAB_WEB_DIR="${PROJECT_SOURCE_DIR}/web/dist")
