add_executable(kinematics_bench kinematics_bench.cpp)
target_link_libraries(kinematics_bench PRIVATE handlab_analysis handlab_api handlab_warnings)
set_target_properties(kinematics_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(storage_bench storage_bench.cpp)
target_link_libraries(storage_bench PRIVATE handlab_storage handlab_warnings)
set_target_properties(storage_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(acquisition_bench acquisition_bench.cpp)
target_link_libraries(acquisition_bench PRIVATE handlab_server handlab_warnings)
if(TARGET handlab_mock_liberty)  # USB trackers: Liberty HS units emulated by umockdev
  target_link_libraries(acquisition_bench PRIVATE handlab_mock_liberty)
  target_compile_definitions(acquisition_bench PRIVATE HANDLAB_USB_BENCH)
endif()
set_target_properties(acquisition_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(pca_bench pca_bench.cpp)
target_link_libraries(pca_bench PRIVATE handlab_api handlab_warnings)
set_target_properties(pca_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(learning_bench learning_bench.cpp)
target_link_libraries(learning_bench PRIVATE handlab_api handlab_analysis handlab_warnings)
set_target_properties(learning_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(load_bench load_bench.cpp)
target_link_libraries(load_bench PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json
                      handlab_warnings)
set_target_properties(load_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

add_executable(paper_bench paper_bench.cpp)
target_link_libraries(paper_bench PRIVATE handlab_api handlab_analysis handlab_warnings)
set_target_properties(paper_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
