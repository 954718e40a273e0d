# Integration tests: real hrtc processes on 127.0.0.1 (directly and through telementor pair).
# They need the real haptic channel (link), so they exist only once it is in the tree.
if(TARGET hrtc AND TARGET telementor AND EXISTS ${PROJECT_SOURCE_DIR}/hrtc/include/telementor/hrtc/haptic_link.hpp)
  find_package(nlohmann_json 3 REQUIRED)
  telementor_add_tests_in_folder(LIBS telementor::hrtc nlohmann_json::nlohmann_json LABELS integration)
  foreach(t integration_pair_test integration_link_down_test)
    if(TARGET ${t})
      add_dependencies(${t} hrtc telementor)
    endif()
  endforeach()
endif()
