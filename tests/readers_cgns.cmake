# The CGNS reader plugin on files written by the CGNS library (tests/readers_cgns.sh).
if(TARGET egk_plugin_cgns_reader)
  add_executable(cgns_write_sample cgns_write_sample.c)
  target_include_directories(cgns_write_sample SYSTEM PRIVATE ${EGK_CGNS_INCLUDE_DIR})
  target_link_libraries(cgns_write_sample PRIVATE ${EGK_CGNS_LIBRARY})
  add_dependencies(cgns_write_sample egk_plugin_cgns_reader egk_cli)
  add_test(NAME test_readers_cgns
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/readers_cgns.sh $<TARGET_FILE:egk_cli> $<TARGET_FILE:cgns_write_sample>
                   ${CMAKE_CURRENT_SOURCE_DIR}/reader_compare.py ${EGK_TEST_DATA_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/test_readers_cgns.tmp)
  set_tests_properties(test_readers_cgns PROPERTIES SKIP_RETURN_CODE 77 LABELS readers)
  add_dependencies(test_errors egk_plugin_cgns_reader)
endif()
