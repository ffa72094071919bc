# imulab::core — header-first, no I/O, no heap, no exceptions; Eigen only.
add_library(imulab_core INTERFACE)
add_library(imulab::core ALIAS imulab_core)
set_target_properties(imulab_core PROPERTIES EXPORT_NAME core)
target_include_directories(imulab_core INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(imulab_core INTERFACE Eigen3::Eigen)
target_compile_features(imulab_core INTERFACE cxx_std_20)
install(TARGETS imulab_core EXPORT imulabCoreTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
