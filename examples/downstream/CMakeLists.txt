# A project of its own that uses an installed imulab: configure it with
#   cmake -S examples/downstream -B build-downstream -DCMAKE_PREFIX_PATH=<imulab's install prefix>
cmake_minimum_required(VERSION 3.25)
project(imulab_downstream LANGUAGES CXX)

find_package(imulab 0.1 REQUIRED)  # imulab::core; `COMPONENTS host` adds imulab::io, imulab::pipeline, ...

add_executable(yaw_spin main.cpp)
target_link_libraries(yaw_spin PRIVATE imulab::core)
