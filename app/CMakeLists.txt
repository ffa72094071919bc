# The `imulab` command.
file(GLOB IMULAB_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_executable(imulab ${IMULAB_APP_SOURCES})
target_link_libraries(imulab PRIVATE imulab::host CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
imulab_warnings(imulab)
install(TARGETS imulab EXPORT imulabTargets)
