# libFuzzer targets (cmake -DEGK_FUZZ=ON with clang): one per reader plugin and one for the fit entry.
# Run: tests/fuzz/run.sh BUILD_DIR TARGET SECONDS (docs/reliability.md).
foreach(format plot3d csv vtk)
  add_executable(fuzz_${format} fuzz_reader.c)
  target_compile_definitions(fuzz_${format} PRIVATE EGK_FUZZ_FORMAT="${format}")
  target_link_libraries(fuzz_${format} PRIVATE egk)
  target_link_options(fuzz_${format} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${format} PROPERTIES LINKER_LANGUAGE CXX)  # UBSan's C++ runtime for libegk
  add_dependencies(fuzz_${format} egk_plugin_plot3d egk_plugin_csv_reader egk_plugin_vtk_reader)
endforeach()
add_executable(fuzz_fit fuzz_fit.c)
target_link_libraries(fuzz_fit PRIVATE egk m)
target_link_options(fuzz_fit PRIVATE -fsanitize=fuzzer)
set_target_properties(fuzz_fit PROPERTIES LINKER_LANGUAGE CXX)
