# The host libraries, one per folder, each with its own dependencies (docs/architecture.md). They
# may throw at their edges. Includes run downward: io ← rosbag ← hdf5, sim, calib, estimators ←
# analysis, pipeline ← live.
include(${PROJECT_SOURCE_DIR}/cmake/imulabLibrary.cmake)
add_subdirectory(io)
add_subdirectory(rosbag)
add_subdirectory(hdf5)
add_subdirectory(estimators)
add_subdirectory(sim)
add_subdirectory(calib)
add_subdirectory(analysis)
add_subdirectory(pipeline)
add_subdirectory(live)

# imulab::host — every host library at once, for the tests, the benchmarks and projects that want it all.
add_library(imulab_host INTERFACE)
add_library(imulab::host ALIAS imulab_host)
set_target_properties(imulab_host PROPERTIES EXPORT_NAME host)
target_link_libraries(imulab_host INTERFACE imulab::io imulab::rosbag imulab::hdf5 imulab::estimators imulab::sim
  imulab::calib imulab::analysis imulab::pipeline imulab::live)
install(TARGETS imulab_host EXPORT imulabHostTargets)
