# The egk program and the examples: written against the public C API only.
find_package(PNG REQUIRED)
add_executable(egk_cli egk/main.c egk/demo_data.c egk/eval.c egk/render.c egk/png_slice.c egk/flags.c)
set_target_properties(egk_cli PROPERTIES OUTPUT_NAME egk)
target_link_libraries(egk_cli PRIVATE egk PNG::PNG m)
target_compile_options(egk_cli PRIVATE -Wall -Wextra)
set_target_properties(egk_cli PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib"
                                         INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS egk_cli RUNTIME DESTINATION bin)

# The fit-time benchmark (docs/benchmarks.md); not a test.
add_executable(egk_bench bench/bench.c)
target_link_libraries(egk_bench PRIVATE egk m)
set_target_properties(egk_bench PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# MPI domain decomposition (Debian: libopenmpi-dev openmpi-bin); MPI stays out of egk.h and libegk.
find_package(MPI COMPONENTS C)
if(MPI_C_FOUND)
  add_executable(egk_mpi_example mpi/egk_mpi_example.c)
  target_link_libraries(egk_mpi_example PRIVATE egk MPI::MPI_C m)
  target_compile_options(egk_mpi_example PRIVATE -Wall -Wextra)
  set_target_properties(egk_mpi_example PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
else()
  message(WARNING "MPI not found: examples/mpi is not built (run ./setup.sh)")
endif()

# In situ: value updates, warm refits, a numbered VDB sequence.
add_executable(egk_insitu_example insitu/egk_insitu_example.c)
target_link_libraries(egk_insitu_example PRIVATE egk m)
target_compile_options(egk_insitu_example PRIVATE -Wall -Wextra)
set_target_properties(egk_insitu_example PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

# Fortran: module egk (capi/fortran/egk.f90).
if(TARGET egk_fortran)
  add_executable(egk_fortran_example fortran/fit_grid.f90)
  target_link_libraries(egk_fortran_example PRIVATE egk_fortran)
  set_target_properties(egk_fortran_example PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
endif()

# The reconstruction study (docs/evaluation.md): errors at random points inside the cells.
add_executable(egk_reconstruct_probe bench/reconstruct_probe.cpp)
target_link_libraries(egk_reconstruct_probe PRIVATE egk egk_impl)

# The X-ray fidelity reference (docs/rendering.md): kernel X-ray vs exact X-rays through the tetrahedra.
add_executable(egk_xray_reference bench/xray_reference.cpp)
target_link_libraries(egk_xray_reference PRIVATE egk egk_impl)

# The Blender add-on (docs/blender.md): a zip that Blender's Preferences > Add-ons > Install takes,
# built from examples/blender/egk_importer and installed to share/egk/blender.
set(egk_blender_zip ${CMAKE_BINARY_DIR}/share/egk/blender/egk_importer.zip)
add_custom_command(OUTPUT ${egk_blender_zip}
                   COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/share/egk/blender
                   COMMAND ${CMAKE_COMMAND} -E tar cf ${egk_blender_zip} --format=zip egk_importer/__init__.py
                   WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/blender
                   DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/blender/egk_importer/__init__.py
                   COMMENT "Zipping the Blender add-on")
add_custom_target(egk_blender_addon ALL DEPENDS ${egk_blender_zip})
install(FILES ${egk_blender_zip} DESTINATION ${CMAKE_INSTALL_DATADIR}/egk/blender)

# The ParaView plugin (docs/paraview.md): egk_paraview_plugin.xml, the script egk_paraview_filter.py
# embedded (XML-escaped) in its two filters; made at configure time, installed to share/egk/paraview.
function(egk_xml_escape text out)
  string(REPLACE "&" "&amp;" text "${text}")
  string(REPLACE "<" "&lt;" text "${text}")
  string(REPLACE ">" "&gt;" text "${text}")
  string(REPLACE "\"" "&quot;" text "${text}")
  string(REPLACE "\n" "&#xa;" text "${text}")
  set(${out} "${text}" PARENT_SCOPE)
endfunction()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS paraview/egk_paraview_filter.py
                                                              paraview/common_properties.xml)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/paraview/egk_paraview_filter.py egk_pv_script)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/paraview/common_properties.xml EGK_PV_COMMON)
egk_xml_escape("${egk_pv_script}\nrequest_data(self, False, ScalarArray, Method, Ghosts, 0, PackageFolder)\n"
               EGK_PV_KERNELS_SCRIPT)
egk_xml_escape("${egk_pv_script}\nrequest_data(self, True, ScalarArray, Method, Ghosts, Resolution, PackageFolder)\n"
               EGK_PV_RESAMPLED_SCRIPT)
egk_xml_escape("${egk_pv_script}\nwhole_extent(self, Resolution)\n" EGK_PV_INFORMATION_SCRIPT)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/paraview/egk_paraview_plugin.xml.in
               ${CMAKE_BINARY_DIR}/share/egk/paraview/egk_paraview_plugin.xml @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/share/egk/paraview/egk_paraview_plugin.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/egk/paraview)
