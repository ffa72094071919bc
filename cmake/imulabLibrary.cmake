# One host library per folder: host/NAME/{src,include/imulab/NAME} becomes the static library
# imulab::NAME. PUBLIC are the libraries its headers expose, PRIVATE what only its sources use.
#   imulab_library(NAME PUBLIC dep... PRIVATE dep...)
function(imulab_library name)
  cmake_parse_arguments(ARG "" "" "PUBLIC;PRIVATE" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  add_library(imulab_${name} STATIC ${sources})
  add_library(imulab::${name} ALIAS imulab_${name})
  set_target_properties(imulab_${name} PROPERTIES EXPORT_NAME ${name} POSITION_INDEPENDENT_CODE ON)
  target_include_directories(imulab_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(imulab_${name} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  imulab_warnings(imulab_${name})
  install(TARGETS imulab_${name} EXPORT imulabHostTargets)
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()
