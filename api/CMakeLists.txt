configure_file(src/build_info.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/build_info.h @ONLY)

# JSON Schemas (schemas/) and the default protocols ship inside the binary.
set(HANDLAB_EMBEDDED_FILES schemas/protocol.schema.json schemas/participant.schema.json
    schemas/session.schema.json schemas/session-update.schema.json schemas/boresight.schema.json
    schemas/trial-update.schema.json schemas/trial-start.schema.json schemas/trial-next.schema.json
    schemas/tracker.schema.json schemas/boresight-capture.schema.json
    schemas/tracker-connect.schema.json schemas/session-run.schema.json
    schemas/job-request.schema.json schemas/pipeline.schema.json
    schemas/pipeline-run.schema.json schemas/jobs/pca.schema.json
    schemas/jobs/joint-angles.schema.json schemas/jobs/validation.schema.json
    schemas/jobs/joint-ranking.schema.json schemas/jobs/sensor-reduction.schema.json
    schemas/jobs/autoencoder.schema.json schemas/jobs/report.schema.json
    schemas/session-model.schema.json schemas/hand-points.schema.json
    schemas/token.schema.json schemas/login.schema.json schemas/answers.schema.json
    schemas/trial-event.schema.json
    api/protocols/shenoy2022.json api/pipelines/shenoy2022.pipeline.json
    api/pipelines/shenoy2022-grouped.pipeline.json)
set(embedded_cpp ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_files.cpp)
list(TRANSFORM HANDLAB_EMBEDDED_FILES PREPEND ${CMAKE_SOURCE_DIR}/ OUTPUT_VARIABLE embedded_deps)
add_custom_command(
  OUTPUT ${embedded_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUT=${embedded_cpp} -DNAMESPACE=handlab::api::detail
          -DBASE=${CMAKE_SOURCE_DIR} "-DFILES=${HANDLAB_EMBEDDED_FILES}"
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  DEPENDS ${embedded_deps} ${CMAKE_SOURCE_DIR}/cmake/embed_files.cmake
  VERBATIM)

# The readers of what clients send (CSV files, NDJSON frames, JSON and its schemas): a library of
# their own, so the fuzz targets (tests/fuzz) build them without the rest of api.
add_library(handlab_api_io STATIC
  src/errors.cpp
  src/log.cpp
  src/schema.cpp
  src/io/csv.cpp
  src/io/recording_csv.cpp
  src/io/boresight_csv.cpp
  src/io/stream_frame.cpp
  src/io/xdf.cpp
  src/io/temp_file.cpp
  ${embedded_cpp})
target_include_directories(handlab_api_io PUBLIC include)
# valijson's headers: Debian's libvalijson-dev, or its headers alone where scripts/setup put them.
find_path(VALIJSON_INCLUDE_DIR valijson/validator.hpp PATHS /usr/local/include REQUIRED)
target_include_directories(handlab_api_io SYSTEM PRIVATE ${VALIJSON_INCLUDE_DIR})
target_link_libraries(handlab_api_io PUBLIC handlab_analysis nlohmann_json::nlohmann_json
                      PRIVATE XDF::xdf pugixml::pugixml handlab_warnings)

add_library(handlab_api
  src/version.cpp
  src/joints.cpp
  src/protocols.cpp
  src/import.cpp
  src/export.cpp
  src/auth.cpp
  src/openapi.cpp
  src/rest.cpp
  src/routes_study.cpp
  src/routes_data.cpp
  src/routes_recording.cpp
  src/recording.cpp
  src/trackers.cpp
  src/boresight.cpp
  src/stored_joints.cpp
  src/job_requests.cpp
  src/study.cpp
  src/routes_jobs.cpp
  src/json_rows.cpp
  src/io/tar.cpp
  src/io/gzip.cpp
  src/jobs/jobs.cpp
  src/jobs/pca.cpp
  src/jobs/joint_angles.cpp
  src/jobs/validation.cpp
  src/jobs/pipelines.cpp
  src/jobs/learning.cpp
  src/jobs/joint_ranking.cpp
  src/jobs/sensor_reduction.cpp
  src/jobs/report.cpp
  src/jobs/autoencoder.cpp
  src/reduced.cpp
  src/trial_statistics.cpp
  src/network_json.cpp
  src/tracker_kind.cpp
  src/live.cpp
  src/figures/svg.cpp
  src/figures/raster.cpp
  src/figures/hand.cpp)
target_include_directories(handlab_api PUBLIC include
                           PRIVATE src ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_include_directories(handlab_api SYSTEM PRIVATE ${VALIJSON_INCLUDE_DIR})  # valijson
target_link_libraries(handlab_api PUBLIC handlab_api_io handlab_analysis handlab_storage
                      nlohmann_json::nlohmann_json
                      PRIVATE OpenSSL::Crypto ZLIB::ZLIB PkgConfig::RSVG handlab_warnings)
