# cmake -P script: runs the Cortex-M3 build of run_core.cpp in QEMU and the host build, and compares.
# Inputs: QEMU, ARM_SIZE, ARM_NM, ELF, HOST_EXE.
#
# Agreement required:
#  - the codec line exactly (frame count, byte count, CRC-16 of the whole byte stream, decode result):
#    integer code must give the same bytes on both;
#  - every printed quaternion component within kTol = 2e-5 (absolute; components are in [-1, 1]).
#    Both builds compute in IEEE-754 float with the same source, but not the same instructions: the
#    host's Eigen uses SSE (other summation orders in 3x3 and 9x9 products), its libm (glibc) and
#    newlib differ in the last ulp of sinf/cosf/atan2f, and the M3 runs soft-float routines. Each such
#    difference is a few float ulps (6e-8 each) per step; the filters are stable (they pull errors back
#    toward the accelerometer's tilt), so the differences do not grow like a random walk over 2800
#    steps: 2e-5 (≈ 300 ulps, 0.002°) is far below any estimator's error (0.1° and more) and far above
#    rounding, so a wrong build (another type, a miscompiled path, wrong sample conversion) fails.
#    Measured with Debian 12's g++ 12 (host) and arm-none-eabi-gcc 12 + newlib: identical at 1e-9.
set(kTol 2e-5)
set(kTol_1e9 20000)  # the same in the 1e-9 units run_core prints
foreach(v QEMU ARM_SIZE)
  if(NOT ${v} OR NOT EXISTS "${${v}}")
    message(FATAL_ERROR "${v} not found ('${${v}}'): the Cortex-M3 run needs qemu-system-arm and "
      "gcc-arm-none-eabi (scripts/setup.sh installs them: qemu-system-arm, gcc-arm-none-eabi, "
      "libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib), then re-run cmake and build.")
  endif()
endforeach()
if(NOT EXISTS "${ELF}")
  message(FATAL_ERROR "${ELF} was not built: arm-none-eabi-gcc/g++ were not found when cmake ran "
    "(scripts/setup.sh installs gcc-arm-none-eabi); re-run cmake and build.")
endif()

# -icount shift=0: every instruction advances virtual time by exactly 1 ns (deterministic timing).
execute_process(COMMAND "${QEMU}" -M mps2-an385 -cpu cortex-m3 -nographic -monitor none -serial none
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "${ELF}"
  RESULT_VARIABLE qrc OUTPUT_VARIABLE qout ERROR_VARIABLE qerr TIMEOUT 240)
if(NOT qrc EQUAL 0)
  message(FATAL_ERROR "QEMU run failed (${qrc}):\n${qout}\n${qerr}")
endif()
execute_process(COMMAND "${HOST_EXE}" RESULT_VARIABLE hrc OUTPUT_VARIABLE hout ERROR_VARIABLE herr)
if(NOT hrc EQUAL 0)
  message(FATAL_ERROR "host build failed (${hrc}):\n${hout}\n${herr}")
endif()

function(lines_starting prefix text outvar)
  string(REPLACE "\r" "" text "${text}")
  string(REPLACE "\n" ";" all "${text}")
  set(r "")
  foreach(l IN LISTS all)
    if(l MATCHES "^${prefix} ")
      list(APPEND r "${l}")
    endif()
  endforeach()
  set(${outvar} "${r}" PARENT_SCOPE)
endfunction()

foreach(what codec firmware)
  lines_starting("${what}" "${qout}" qc)
  lines_starting("${what}" "${hout}" hc)
  if(NOT qc OR NOT qc STREQUAL hc)
    message(FATAL_ERROR "${what} line differs:\n  qemu: ${qc}\n  host: ${hc}")
  endif()
  message(STATUS "${what} (both): ${qc}")
endforeach()

lines_starting("q" "${qout}" qq)
lines_starting("q" "${hout}" hq)
list(LENGTH qq nq)
list(LENGTH hq nh)
if(nq EQUAL 0 OR NOT nq EQUAL nh)
  message(FATAL_ERROR "quaternion lines: ${nq} from QEMU, ${nh} from the host")
endif()
math(EXPR last "${nq} - 1")
set(worst 0)
set(worst_line "")
foreach(i RANGE ${last})
  list(GET qq ${i} a)
  list(GET hq ${i} b)
  string(REPLACE " " ";" a "${a}")
  string(REPLACE " " ";" b "${b}")
  list(GET a 1 name_a)
  list(GET b 1 name_b)
  list(GET a 2 k_a)
  list(GET b 2 k_b)
  if(NOT name_a STREQUAL name_b OR NOT k_a STREQUAL k_b)
    message(FATAL_ERROR "line ${i}: QEMU has ${name_a} ${k_a}, the host ${name_b} ${k_b}")
  endif()
  foreach(c 3 4 5 6)
    list(GET a ${c} x)
    list(GET b ${c} y)
    # run_core prints components in units of 1e-9 as integers (cmake's math() is integer only).
    set(n_x ${x})
    set(n_y ${y})
    math(EXPR d "${n_x} - ${n_y}")
    if(d LESS 0)
      math(EXPR d "0 - ${d}")
    endif()
    if(d GREATER worst)
      set(worst ${d})
      list(JOIN a " " wa)
      list(JOIN b " " wb)
      set(worst_line "qemu '${wa}' host '${wb}'")
    endif()
  endforeach()
endforeach()
math(EXPR tol_n "${kTol_1e9}")
message(STATUS "quaternions: ${nq} lines compared, largest component difference ${worst}e-9 (tolerance ${kTol})")
if(worst GREATER tol_n)
  message(FATAL_ERROR "QEMU and host differ by ${worst}e-9 > ${kTol}: ${worst_line}")
endif()

lines_starting("timer" "${qout}" qt)
lines_starting("instructions" "${qout}" qi)
message(STATUS "${qt}")
foreach(l IN LISTS qi)
  message(STATUS "${l}")
endforeach()
execute_process(COMMAND "${ARM_SIZE}" "${ELF}" OUTPUT_VARIABLE size_out)
message(STATUS "arm-none-eabi-size ${ELF}:\n${size_out}")
if(ARM_NM AND EXISTS "${ARM_NM}")
  execute_process(COMMAND "${ARM_NM}" -S -C "${ELF}" OUTPUT_VARIABLE nm_out)
  string(REGEX MATCHALL "[0-9a-f]+ [0-9a-f]+ [rRtTdDvV] kInput[A-Za-z]+" input_syms "${nm_out}")
  message(STATUS "the embedded input (flash, not part of the program): ${input_syms}")
endif()
