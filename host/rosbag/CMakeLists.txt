# imulab::rosbag — ROS 2 bags: MCAP files (zstd and lz4 chunks) and rosbag2's sqlite3 storage, their
# CDR messages, read into and written from recordings. The only library that links zstd, lz4 and
# SQLite.
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(SQLITE3 REQUIRED IMPORTED_TARGET sqlite3)
imulab_library(rosbag PUBLIC imulab::io PRIVATE fmt::fmt PkgConfig::ZSTD PkgConfig::LZ4 PkgConfig::SQLITE3)
