# The Liberty codec is pure bytes ↔ records: a library of its own for the fuzz targets.
add_library(handlab_liberty_codec STATIC src/acquisition/liberty_codec.cpp)
target_include_directories(handlab_liberty_codec PUBLIC include)
target_link_libraries(handlab_liberty_codec PRIVATE handlab_warnings)

add_library(handlab_server
  src/cli.cpp
  src/commands.cpp
  src/data_commands.cpp
  src/jobs/job_command.cpp
  src/jobs/job_runner.cpp
  src/jobs/pipeline_command.cpp
  src/jobs/worker_command.cpp
  src/acquisition/liberty_emulator.cpp
  src/acquisition/emulate_command.cpp
  src/acquisition/devices_command.cpp
  src/acquisition/emulator_port.cpp
  src/acquisition/liberty_driver.cpp
  src/acquisition/serial_transport.cpp
  src/acquisition/usb_transport.cpp
  src/acquisition/simulated_tracker.cpp
  src/acquisition/feed.cpp
  src/acquisition/live_hub.cpp
  src/acquisition/sources.cpp
  src/acquisition/recorder.cpp
  src/acquisition/record_command.cpp
  src/acquisition/session_acquisition.cpp
  src/acquisition/session_live.cpp
  src/acquisition/tracker_feed.cpp
  src/acquisition/session_runner.cpp
  src/http.cpp
  src/http_connection.cpp)
target_include_directories(handlab_server PUBLIC include)
target_link_libraries(handlab_server PUBLIC handlab_liberty_codec handlab_api handlab_storage handlab_analysis PRIVATE PkgConfig::HTTPLIB OpenSSL::SSL PkgConfig::LIBUSB
                      handlab_warnings)

add_executable(handlab src/main.cpp)
target_link_libraries(handlab PRIVATE handlab_server handlab_warnings)
set_target_properties(handlab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# The web pages are found beside the executable (server/src/commands.cpp): share/handlab/web in
# its directory (here, the build tree: a link to the source's web/, so edits are served at once)
# or in its parent directory (installed).
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/share/handlab)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/web ${CMAKE_BINARY_DIR}/share/handlab/web SYMBOLIC)

include(GNUInstallDirs)
install(TARGETS handlab RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# What index.html and cue.html load: the pages, styles, scripts and the libraries scripts/setup
# copies into web/vendor/; not the browser tests, npm's files or dot files.
set(HANDLAB_WEB_VENDOR three.module.js three.core.js uPlot.esm.js uPlot.min.css)
install(CODE "
  foreach(f ${HANDLAB_WEB_VENDOR})
    if(NOT EXISTS \"${CMAKE_SOURCE_DIR}/web/vendor/\${f}\")
      message(FATAL_ERROR \"web/vendor/\${f} is missing: run scripts/setup before installing\")
    endif()
  endforeach()")
install(FILES ${CMAKE_SOURCE_DIR}/web/index.html ${CMAKE_SOURCE_DIR}/web/cue.html
              ${CMAKE_SOURCE_DIR}/web/style.css
        DESTINATION ${CMAKE_INSTALL_DATADIR}/handlab/web)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/web/js ${CMAKE_SOURCE_DIR}/web/vendor
        DESTINATION ${CMAKE_INSTALL_DATADIR}/handlab/web
        PATTERN ".*" EXCLUDE)
