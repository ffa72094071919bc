# The libFuzzer targets (scripts/fuzz configures, builds and runs them). NAME_fuzz.cpp becomes the
# program NAME_fuzz, linked with the libraries it exercises, which an IMULAB_FUZZ build compiles once
# with the fuzzer's coverage instrumentation, ASan and UBSan; its seed corpus is fuzz/corpus/NAME.
add_custom_target(fuzz_targets)
function(imulab_fuzz_target name)
  add_executable(${name}_fuzz ${name}_fuzz.cpp)
  target_link_libraries(${name}_fuzz PRIVATE ${ARGN})
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  imulab_warnings(${name}_fuzz)
  add_dependencies(fuzz_targets ${name}_fuzz)
endfunction()

imulab_fuzz_target(decoder imulab::core)       # the wire decoder (core/protocol.hpp)
imulab_fuzz_target(csv imulab::io)             # the CSV reader, its dialect detection and chunks
imulab_fuzz_target(text_line imulab::io)       # the text-line parser, live lines and files
imulab_fuzz_target(calibration imulab::io)     # the calibration-file loader
# The request rules and JSON body readers of `imulab serve` (app/src/serve/http.cpp, compiled in).
imulab_fuzz_target(http_body fmt::fmt nlohmann_json::nlohmann_json)
target_sources(http_body_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/app/src/serve/http.cpp)
target_include_directories(http_body_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/app/src)
