# The .deb CPack makes of the build tree (cmake -P this file with -DBINARY_DIR=... -DSOURCE_DIR=...
# -DWORK_DIR=...): `cpack -G DEB`, then its contents and control fields as dpkg-deb reads them — the
# command at usr/bin/imulab, the page (when web/dist is built), the headers and the CMake package; a
# Depends field with the command's shared libraries (dpkg-shlibdeps) and Eigen for the headers.
cmake_minimum_required(VERSION 3.25)
file(REMOVE_RECURSE ${WORK_DIR})
find_program(DPKG_DEB dpkg-deb REQUIRED)

execute_process(
  COMMAND ${CMAKE_CPACK_COMMAND} -G DEB --config ${BINARY_DIR}/CPackConfig.cmake -B ${WORK_DIR}
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cpack -G DEB failed:\n${out}\n${err}")
endif()
file(GLOB debs ${WORK_DIR}/*.deb)
list(LENGTH debs n)
if(NOT n EQUAL 1)
  message(FATAL_ERROR "cpack made ${n} .deb files in ${WORK_DIR}: ${debs}")
endif()

execute_process(COMMAND ${DPKG_DEB} -c ${debs} RESULT_VARIABLE rc OUTPUT_VARIABLE listing ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dpkg-deb -c ${debs} failed:\n${err}")
endif()
set(expected
  "./usr/bin/imulab"
  "./usr/include/imulab/core/quaternion.hpp"
  "./usr/include/imulab/core/estimators/error_state_kf.hpp"
  "./usr/include/imulab/io/trajectory.hpp"
  "./usr/include/imulab/version.hpp"
  "/cmake/imulab/imulabConfig.cmake"
  "/cmake/imulab/imulabCoreTargets.cmake")
if(EXISTS ${SOURCE_DIR}/web/dist/index.html)
  list(APPEND expected "./usr/share/imulab/web/index.html")
endif()
foreach(path ${expected})
  string(FIND "${listing}" "${path}\n" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${debs} has no ${path}:\n${listing}")
  endif()
endforeach()
# The command is executable (the listing's mode of usr/bin/imulab).
if(NOT listing MATCHES "-rwxr-xr-x [^\n]* \\./usr/bin/imulab\n")
  message(FATAL_ERROR "usr/bin/imulab is not mode 0755 in ${debs}:\n${listing}")
endif()

execute_process(COMMAND ${DPKG_DEB} -f ${debs} Package Version Architecture Depends
  RESULT_VARIABLE rc OUTPUT_VARIABLE fields ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dpkg-deb -f ${debs} failed:\n${err}")
endif()
# dpkg-shlibdeps names the libraries' packages: libc and the C++ runtime for any build of the command,
# HDF5 (the BROAD reader) and libserialport (the port list) for this one.
foreach(dep "libc6" "libstdc\\+\\+6" "libhdf5" "libserialport" "libeigen3-dev")
  if(NOT fields MATCHES "Depends:[^\n]*${dep}")
    message(FATAL_ERROR "${debs}: Depends lacks ${dep}:\n${fields}")
  endif()
endforeach()
message(STATUS "${debs}:\n${fields}")
file(REMOVE_RECURSE ${WORK_DIR})
