# rendering/: 6-DOF haptic rendering with uniform hardness perception (Chapter 4): the
# Freedom6S seam and simulation, the stick-on-ball scene, the three compensations, the
# device identification and the hardness study. Pure computation on Eigen.
add_library(telementor_rendering
  src/freedom6s.cpp
  src/hand.cpp
  src/identification.cpp
  src/live_session.cpp
  src/renderer.cpp
  src/scene.cpp
  src/study.cpp)
add_library(telementor::rendering ALIAS telementor_rendering)
target_include_directories(telementor_rendering PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_rendering PUBLIC telementor::core telementor::predictor Eigen3::Eigen)
telementor_add_warnings(telementor_rendering)
