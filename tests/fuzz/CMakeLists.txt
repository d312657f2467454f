# libFuzzer targets (HANDLAB_FUZZ=ON, clang): one executable per reader of outside bytes.
# tests/fuzz/run builds them, replays each one's kept crash inputs and fuzzes it for a bounded time.
function(handlab_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${F_LIBS} handlab_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_property(GLOBAL APPEND PROPERTY HANDLAB_FUZZERS ${name})
endfunction()

handlab_fuzzer(recording_csv_fuzz LIBS handlab_api_io)
handlab_fuzzer(boresight_csv_fuzz LIBS handlab_api_io)
handlab_fuzzer(liberty_codec_fuzz LIBS handlab_liberty_codec)
handlab_fuzzer(json_body_fuzz LIBS handlab_api_io)
handlab_fuzzer(stream_frame_fuzz LIBS handlab_api_io)
handlab_fuzzer(xdf_fuzz LIBS handlab_api_io)
add_executable(xdf_seed xdf_seed.cpp)  # its seed, by the tests' XDF writer
target_include_directories(xdf_seed PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../support)

get_property(fuzzers GLOBAL PROPERTY HANDLAB_FUZZERS)
add_custom_target(fuzzers DEPENDS ${fuzzers} xdf_seed)
