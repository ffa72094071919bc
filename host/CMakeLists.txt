# imulab::host — I/O, logs, datasets, simulation, fitting; may throw at its edges.
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSERIALPORT REQUIRED IMPORTED_TARGET libserialport)
file(GLOB IMULAB_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(imulab_host STATIC ${IMULAB_HOST_SOURCES})
add_library(imulab::host ALIAS imulab_host)
set_target_properties(imulab_host PROPERTIES EXPORT_NAME host)
target_include_directories(imulab_host PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(imulab_host SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(imulab_host PUBLIC imulab::core fmt::fmt
  PRIVATE nlohmann_json::nlohmann_json ${HDF5_C_LIBRARIES} Threads::Threads Boost::boost PkgConfig::LIBSERIALPORT util)
imulab_warnings(imulab_host)
install(TARGETS imulab_host EXPORT imulabTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
