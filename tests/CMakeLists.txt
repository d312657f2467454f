find_package(GTest REQUIRED)
include(GoogleTest)

add_library(handlab_test_support STATIC support/test_data.cpp)
target_include_directories(handlab_test_support PUBLIC support)
target_link_libraries(handlab_test_support PUBLIC handlab_analysis nlohmann_json::nlohmann_json
                      GTest::gtest GTest::gtest_main PRIVATE handlab_warnings)
target_compile_definitions(handlab_test_support PRIVATE
                           HANDLAB_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

# One test executable per module; its sources are compiled as one unity unit to keep builds fast.
function(handlab_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE handlab_test_support ${T_LIBS} handlab_warnings)
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

handlab_test(analysis_tests
  SOURCES analysis/quaternion_test.cpp analysis/rotation_test.cpp analysis/average_test.cpp
          analysis/filter_test.cpp analysis/kinematics_test.cpp analysis/pipeline_small_test.cpp
          analysis/simulator_test.cpp analysis/pca_test.cpp analysis/forest_test.cpp
          analysis/network_test.cpp analysis/clock_test.cpp
  LIBS handlab_analysis)

handlab_test(api_tests
  SOURCES api/csv_test.cpp api/recording_csv_test.cpp api/boresight_csv_test.cpp api/joints_test.cpp
          api/protocols_test.cpp api/import_export_test.cpp api/figures_test.cpp
          api/reduced_test.cpp api/schema_test.cpp api/login_test.cpp api/xdf_test.cpp
          api/learning_test.cpp api/log_test.cpp api/recording_test.cpp
          api/boresight_test.cpp api/study_records_test.cpp api/jobs_test.cpp
          api/jobs_learning_test.cpp
          api/trial_statistics_test.cpp api/network_json_test.cpp api/tracker_kind_test.cpp
          api/live_test.cpp
  LIBS handlab_api handlab_test_database SQLite::SQLite3)
add_test(NAME api_tests.postgresql
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/support/with_postgres $<TARGET_FILE:api_tests>)

# A test's database: SQLite in memory, or a new one of tests/support/with_postgres's cluster.
add_library(handlab_test_database STATIC support/test_database.cpp)
target_include_directories(handlab_test_database PUBLIC support)
target_link_libraries(handlab_test_database PUBLIC handlab_storage PRIVATE PkgConfig::LIBPQ
                      GTest::gtest handlab_warnings)

handlab_test(storage_tests
  SOURCES storage/database_test.cpp storage/study_test.cpp storage/jobs_test.cpp
          storage/trackers_test.cpp storage/group_commit_test.cpp
  LIBS handlab_storage handlab_test_database PkgConfig::LIBPQ SQLite::SQLite3)
# The same tests on PostgreSQL, but those of SQLite's files (backup, upgrades of old files).
add_test(NAME storage_tests.postgresql
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/support/with_postgres --tls $<TARGET_FILE:storage_tests>
                 --gtest_filter=-Backup.*:Migrations.*:Database.RefusesADatabaseFromANewerHandLab:Database.UnopenablePath*)
set_tests_properties(storage_tests.postgresql api_tests.postgresql PROPERTIES SKIP_RETURN_CODE 77)

handlab_test(server_tests
  SOURCES server/cli_test.cpp server/paper_test.cpp server/http_test.cpp server/rest_test.cpp server/imports_api_test.cpp
          server/liberty_codec_test.cpp server/liberty_emulator_test.cpp server/liberty_driver_test.cpp
          server/simulated_tracker_test.cpp server/recorder_test.cpp
          server/feed_test.cpp server/acquisition_api_test.cpp server/live_api_test.cpp
          server/devices_api_test.cpp server/jobs_api_test.cpp server/servers_test.cpp
  LIBS handlab_server handlab_test_database PkgConfig::HTTPLIB SQLite::SQLite3)
target_compile_definitions(server_tests PRIVATE HANDLAB_BINARY="$<TARGET_FILE:handlab>")
add_dependencies(server_tests handlab)
# Every test with a database again on PostgreSQL (about 3.5 min; in the release build only: the
# storage tests cover the engine under the sanitizers), but the device codecs, drivers and feeds
# (no database) and those of SQLite's disk (KeepFree, SmallDisk).
if(NOT HANDLAB_SANITIZE AND NOT HANDLAB_TSAN)
  add_test(NAME server_tests.postgresql
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/support/with_postgres $<TARGET_FILE:server_tests>
                   --gtest_filter=-LibertyCodec.*:LibertyEmulator*:LibertyDriver.*:SimulatedTracker.*:Feed.*:LiveHub.*:SerialLine.*:KeepFree.*:SmallDisk.*)
  set_tests_properties(server_tests.postgresql PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()

# A Liberty on USB through libusb against umockdev's emulated usbdevfs (Debian umockdev,
# libumockdev-dev): the tests run with umockdev's preload library, after AddressSanitizer's
# runtime in a sanitizer build (it must come first in the library list). Not under TSan.
pkg_check_modules(UMOCKDEV IMPORTED_TARGET umockdev-1.0)
set(HANDLAB_USB_PRELOAD libumockdev-preload.so.0)
if(HANDLAB_SANITIZE)
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so
                  OUTPUT_VARIABLE asan_runtime OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(HANDLAB_USB_PRELOAD "${asan_runtime}:${HANDLAB_USB_PRELOAD}")
endif()
if(UMOCKDEV_FOUND AND NOT HANDLAB_TSAN)
  add_library(handlab_mock_liberty STATIC usb/mock_liberty.cpp)  # also bench/'s USB trackers
  target_include_directories(handlab_mock_liberty PUBLIC usb)
  target_link_libraries(handlab_mock_liberty PUBLIC handlab_server PkgConfig::UMOCKDEV
                        PRIVATE handlab_warnings)
  add_executable(usb_tests usb/usb_test.cpp)
  target_include_directories(usb_tests PRIVATE server)  # the lab fixture
  target_link_libraries(usb_tests PRIVATE handlab_mock_liberty handlab_test_support handlab_test_database
                        PkgConfig::HTTPLIB SQLite::SQLite3 handlab_warnings)
  gtest_discover_tests(usb_tests TEST_PREFIX "usb." DISCOVERY_TIMEOUT 60 PROPERTIES
                       ENVIRONMENT "LD_PRELOAD=${HANDLAB_USB_PRELOAD}")
elseif(NOT UMOCKDEV_FOUND)
  message(WARNING "umockdev-1.0 not found: the USB tests are not built (scripts/setup)")
endif()

# The browser front end (web/): its unit tests and the browser test in Debian's Chromium
# (scripts/setup --test installs both), in the plain build only.
if(NOT HANDLAB_SANITIZE)
  find_program(HANDLAB_NODE node REQUIRED)
  add_test(NAME web.unit COMMAND ${HANDLAB_NODE} --test ${CMAKE_SOURCE_DIR}/web/tests/unit/)
  # The served OpenAPI document against two standard tools (web/package.json's devDependencies).
  add_test(NAME web.openapi
           COMMAND ${HANDLAB_NODE} ${CMAKE_SOURCE_DIR}/web/tests/openapi.mjs $<TARGET_FILE:handlab>)
  set_tests_properties(web.openapi PROPERTIES TIMEOUT 120)
  add_test(NAME web.browser
           COMMAND ${HANDLAB_NODE} ${CMAKE_SOURCE_DIR}/web/tests/e2e.mjs $<TARGET_FILE:handlab>)
  set_tests_properties(web.browser PROPERTIES TIMEOUT 300
                       ENVIRONMENT HANDLAB_ARTIFACTS=${CMAKE_BINARY_DIR}/test-artifacts)
  # The clients (clients/) against a running server, with Debian's python3 and octave.
  add_test(NAME clients.python COMMAND /usr/bin/python3
           ${CMAKE_CURRENT_SOURCE_DIR}/clients/python_client.py $<TARGET_FILE:handlab>)
  set_tests_properties(clients.python PROPERTIES TIMEOUT 300)
  add_test(NAME clients.matlab COMMAND /usr/bin/python3
           ${CMAKE_CURRENT_SOURCE_DIR}/clients/octave_client.py $<TARGET_FILE:handlab>)
  set_tests_properties(clients.matlab PROPERTIES TIMEOUT 300)
endif()

# Reproducible numbers (issue 17): the standard library's distributions, std::hash of strings and
# std::random_device differ between standard libraries; analysis::Random gives the same numbers
# everywhere, the system's random source gives secrets.
add_test(NAME source.reproducible_random
         COMMAND sh -c "! grep -rnE 'std::[a-z_0-9]+_distribution|std::random_device|std::hash<std::string>' --include=*.cpp --include=*.h analysis api server storage tests bench"
         WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
