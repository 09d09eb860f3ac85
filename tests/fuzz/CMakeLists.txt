# libFuzzer targets (cmake -DEGK_FUZZ=ON with clang): one per reader plugin and one for the fit entry.
# Run: tests/fuzz/run.sh BUILD_DIR TARGET SECONDS (docs/reliability.md).
foreach(format plot3d csv vtk vtu cgns exodus)
  add_executable(fuzz_${format} fuzz_reader.c)
  target_compile_definitions(fuzz_${format} PRIVATE EGK_FUZZ_FORMAT="${format}")
  target_link_libraries(fuzz_${format} PRIVATE egk)
  target_link_options(fuzz_${format} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${format} PROPERTIES LINKER_LANGUAGE CXX)  # UBSan's C++ runtime for libegk
  add_dependencies(fuzz_${format} egk_plugin_plot3d egk_plugin_csv_reader egk_plugin_vtk_reader)
  if(format STREQUAL "cgns" OR format STREQUAL "exodus")
    add_dependencies(fuzz_${format} egk_plugin_${format}_reader)
  endif()
endforeach()
# vtu: the vtk_xml reader; compressed data and extents describe up to 8 x 16384 points per byte (the
# LZMA bound of plugins/vtk_xml_data.hpp, 8 points per cell of a field on cells).
target_compile_definitions(fuzz_vtu PRIVATE EGK_FUZZ_READER="vtk_xml" EGK_FUZZ_POINTS_PER_BYTE=131073)
add_dependencies(fuzz_vtu egk_plugin_vtk_xml_reader)
add_executable(fuzz_fit fuzz_fit.c)
target_link_libraries(fuzz_fit PRIVATE egk m)
target_link_options(fuzz_fit PRIVATE -fsanitize=fuzzer)
set_target_properties(fuzz_fit PROPERTIES LINKER_LANGUAGE CXX)
# egk merge's VDB reading (the vdb exporter's merge through egk_merge_files).
if(TARGET egk_plugin_vdb)
  add_executable(fuzz_merge fuzz_merge.c)
  target_link_libraries(fuzz_merge PRIVATE egk)
  target_link_options(fuzz_merge PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_merge PROPERTIES LINKER_LANGUAGE CXX)
  add_dependencies(fuzz_merge egk_plugin_vdb)
  # oneTBB's concurrent_hash_map, inlined into the exporter, trips UBSan (sanitizer_ignorelist.txt).
  target_compile_options(egk_vdb_openvdb PRIVATE -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/sanitizer_ignorelist.txt)
endif()
# The kernel CSV reader plugin through egk_ensemble_load (egk --kernels).
add_executable(fuzz_kernels fuzz_kernels.c)
target_link_libraries(fuzz_kernels PRIVATE egk m)
add_dependencies(fuzz_kernels egk_plugin_csv_reader egk_plugin_csv_kernels_reader)
target_link_options(fuzz_kernels PRIVATE -fsanitize=fuzzer)
set_target_properties(fuzz_kernels PROPERTIES LINKER_LANGUAGE CXX)
