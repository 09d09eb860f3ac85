# The Exodus II reader plugin on files written by the Exodus library (tests/readers_exodus.sh).
if(TARGET egk_plugin_exodus_reader)
  add_executable(exodus_write_sample exodus_write_sample.c)
  target_include_directories(exodus_write_sample SYSTEM PRIVATE ${EGK_EXODUS_INCLUDE_DIR})
  target_link_libraries(exodus_write_sample PRIVATE ${EGK_EXODUS_LIBRARY} ${EGK_NETCDF_LIBRARY})
  add_dependencies(exodus_write_sample egk_plugin_exodus_reader egk_cli)
  add_test(NAME test_readers_exodus
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/readers_exodus.sh $<TARGET_FILE:egk_cli>
                   $<TARGET_FILE:exodus_write_sample> ${CMAKE_CURRENT_SOURCE_DIR}/reader_compare.py
                   ${CMAKE_CURRENT_BINARY_DIR}/test_readers_exodus.tmp)
  set_tests_properties(test_readers_exodus PROPERTIES LABELS readers)
  add_dependencies(test_errors egk_plugin_exodus_reader)
endif()
