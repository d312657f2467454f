add_library(handlab_analysis
  src/quaternion.cpp
  src/rotation.cpp
  src/average.cpp
  src/filter.cpp
  src/kinematics.cpp
  src/simulator.cpp
  src/pca.cpp
  src/forest.cpp
  src/network.cpp
  src/clock.cpp)
target_include_directories(handlab_analysis PUBLIC include)
target_link_libraries(handlab_analysis PUBLIC Eigen3::Eigen Threads::Threads PRIVATE handlab_warnings)
