# predictor/: estimation and prediction of hand motion (Chapter 3, Appendices A and B).
# Header-heavy Eigen code; sources are picked up from src/ so parallel work needs no edits here.
file(GLOB TELEMENTOR_PREDICTOR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(telementor_predictor ${TELEMENTOR_PREDICTOR_SOURCES})
add_library(telementor::predictor ALIAS telementor_predictor)
target_include_directories(telementor_predictor PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(telementor_predictor PUBLIC Eigen3::Eigen)
telementor_add_warnings(telementor_predictor)
