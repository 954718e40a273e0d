if(TARGET telementor_sweep)
  telementor_add_tests_in_folder(LIBS telementor::sweep)
endif()
