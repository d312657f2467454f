configure_file(src/build_info.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/build_info.h @ONLY)

add_library(handlab_api
  src/errors.cpp
  src/version.cpp
  src/joints.cpp
  src/io/csv.cpp
  src/io/recording_csv.cpp
  src/io/boresight_csv.cpp)
target_include_directories(handlab_api PUBLIC include
                           PRIVATE src ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(handlab_api PUBLIC handlab_analysis handlab_storage nlohmann_json::nlohmann_json
                      PRIVATE handlab_warnings)
