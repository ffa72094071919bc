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

# The core (codec + estimators) as a bare-metal Cortex-M3 program on a recorded input, run in QEMU
# (mps2-an385, semihosting) and compared with the same source built for the host. See run_core.cpp.
find_program(IMULAB_ARM_GCC arm-none-eabi-gcc)
find_program(IMULAB_ARM_SIZE arm-none-eabi-size)
find_program(IMULAB_QEMU_ARM qemu-system-arm)

# The recorded input: a simulated MPU6050 (random motion, seed 7, 200 Hz, 10 s of motion: 2800
# samples) as raw LSB words. Generated once; embed_log reads the log with the host's reader.
add_executable(cortex_m3_embed_log embed_log.cpp)
target_link_libraries(cortex_m3_embed_log PRIVATE imulab::io)
set(m3_gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(OUTPUT ${m3_gen}/recorded_input.inc
  COMMAND ${CMAKE_COMMAND} -E make_directory ${m3_gen}
  COMMAND $<TARGET_FILE:imulab> simulate --scenario random-motion --duration 10 --rate 200 --seed 7
          --out ${m3_gen}/recorded_input.csv
  COMMAND $<TARGET_FILE:cortex_m3_embed_log> ${m3_gen}/recorded_input.csv ${m3_gen}/recorded_input.inc
  DEPENDS cortex_m3_embed_log
  COMMENT "Cortex-M3: embedding a simulated log (seed 7) as the recorded input"
  VERBATIM)
add_custom_target(cortex_m3_recorded_input DEPENDS ${m3_gen}/recorded_input.inc)
add_dependencies(cortex_m3_recorded_input imulab)

# The host build of the same program: the reference the QEMU output is compared with.
add_executable(cortex_m3_run_host run_core.cpp)
target_link_libraries(cortex_m3_run_host PRIVATE imulab::core)
target_include_directories(cortex_m3_run_host PRIVATE ${m3_gen} ${PROJECT_SOURCE_DIR}/firmware/arduino/imulab/src)
add_dependencies(cortex_m3_run_host cortex_m3_recorded_input)
imulab_warnings(cortex_m3_run_host)

set(m3_elf ${CMAKE_CURRENT_BINARY_DIR}/run_core.elf)
if(IMULAB_ARM_GXX AND IMULAB_ARM_GCC)
  # -O2, soft float (the M3 has no FPU), no exceptions/RTTI as the core promises; full newlib with
  # rdimon (semihosting) for printf of floats.
  set(m3_flags -mcpu=cortex-m3 -mthumb -O2 -ffunction-sections -fdata-sections)
  add_custom_command(OUTPUT ${m3_elf}
    COMMAND ${IMULAB_ARM_GCC} ${m3_flags} -c ${CMAKE_CURRENT_SOURCE_DIR}/startup.c -o startup.o
    COMMAND ${IMULAB_ARM_GXX} ${m3_flags} -std=c++20 -fno-exceptions -fno-rtti -Wall -Wextra -Werror
            -I ${PROJECT_SOURCE_DIR}/core/include -I ${m3_gen} -I ${PROJECT_SOURCE_DIR}/firmware/arduino/imulab/src
            -isystem ${EIGEN3_INCLUDE_DIR}
            -MMD -MF run_core.d -c ${CMAKE_CURRENT_SOURCE_DIR}/run_core.cpp -o run_core.o
    COMMAND ${IMULAB_ARM_GXX} -mcpu=cortex-m3 -mthumb --specs=rdimon.specs -T ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an385.ld
            -Wl,--gc-sections startup.o run_core.o -o ${m3_elf}
    DEPENDS run_core.cpp startup.c mps2_an385.ld ${m3_gen}/recorded_input.inc cortex_m3_recorded_input
    DEPFILE ${CMAKE_CURRENT_BINARY_DIR}/run_core.d
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    COMMENT "Cortex-M3: building run_core.elf (arm-none-eabi, soft float)"
    VERBATIM)
  add_custom_target(cortex_m3_run_core ALL DEPENDS ${m3_elf})
  add_dependencies(cortex_m3_run_core cortex_m3_run_host)
endif()

add_test(NAME cortex_m3.qemu_matches_host
  COMMAND ${CMAKE_COMMAND}
    -DQEMU=${IMULAB_QEMU_ARM} -DARM_SIZE=${IMULAB_ARM_SIZE} -DARM_NM=${IMULAB_ARM_NM}
    -DELF=${m3_elf} -DHOST_EXE=$<TARGET_FILE:cortex_m3_run_host>
    -P ${CMAKE_CURRENT_SOURCE_DIR}/compare_outputs.cmake)
set_tests_properties(cortex_m3.qemu_matches_host PROPERTIES LABELS "cortex_m3;firmware" TIMEOUT 300)
