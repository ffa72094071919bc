# Cross-compiles the core for the Arduino Due's Cortex-M3 (no FPU, no heap, no exceptions) and checks
# that the object references no allocator and no exception machinery. See check_core.cmake.
find_program(IMULAB_ARM_GXX arm-none-eabi-g++)
find_program(IMULAB_ARM_NM arm-none-eabi-nm)

add_test(NAME cortex_m3_core_no_heap_no_exceptions
  COMMAND ${CMAKE_COMMAND}
    -DARM_GXX=${IMULAB_ARM_GXX}
    -DARM_NM=${IMULAB_ARM_NM}
    -DCORE_INCLUDE_DIR=${PROJECT_SOURCE_DIR}/core/include
    -DEIGEN_INCLUDE_DIR=${EIGEN3_INCLUDE_DIR}
    -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/core_instantiate.cpp
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/check
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_core.cmake)
set_tests_properties(cortex_m3_core_no_heap_no_exceptions PROPERTIES LABELS "cortex_m3" TIMEOUT 300)
