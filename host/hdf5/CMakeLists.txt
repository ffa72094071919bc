# imulab::hdf5 — the BROAD HDF5 layout, and opening/saving a log in any format by its signature or
# extension (the one entry point the commands use; ROS 2 bags through imulab::rosbag). The only
# library that links HDF5.
imulab_library(hdf5 PUBLIC imulab::io PRIVATE imulab::rosbag ${HDF5_C_LIBRARIES})
target_include_directories(imulab_hdf5 SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
