# Warnings for the project's own targets (not for third-party headers, which come in as SYSTEM).
function(imulab_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
    -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
    -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  if(IMULAB_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
