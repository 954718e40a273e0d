find_package(GTest REQUIRED)
include(GoogleTest)

# Tests mirror sources: tests/<component>/ and tests/integration/, each added once present.
foreach(dir predictor netem proto hrtc security ve_station tools integration fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
