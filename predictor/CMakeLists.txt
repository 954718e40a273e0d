# predictor/: estimation and prediction of hand motion (Chapter 3, Appendices A and B).
add_library(telementor_predictor
  src/csv.cpp
  src/estimation.cpp
  src/imm.cpp
  src/least_squares.cpp
  src/method.cpp
  src/method_selector.cpp
  src/models.cpp
  src/presets.cpp
  src/remote_predictor.cpp
  src/sensor.cpp
  src/trajectory.cpp)
add_library(telementor::predictor ALIAS telementor_predictor)
target_include_directories(telementor_predictor PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_predictor PUBLIC telementor::core Eigen3::Eigen)
telementor_add_warnings(telementor_predictor)
