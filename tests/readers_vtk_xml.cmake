# The VTK XML reader (plugins/read_vtk_xml.cpp) against files that Debian's VTK writes (python3-paraview's vtkmodules for Debian's python3):
# every writer variant, the options, the numeric types, the structured kinds and the parallel files
# (tests/vtk_xml_check.py variants), and Blunt Fin as .vts, whose kernels must equal the PLOT3D original's
# byte for byte (bluntfin; skipped without the datasets).
if(TARGET egk_plugin_vtk_xml_reader)
  find_program(EGK_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
  foreach(mode variants bluntfin)
    add_test(NAME test_vtk_xml_${mode}
             COMMAND ${EGK_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/vtk_xml_check.py $<TARGET_FILE:egk_cli>
                     ${CMAKE_CURRENT_BINARY_DIR}/test_vtk_xml_${mode}.tmp ${mode} ${EGK_TEST_DATA_DIR})
    set_tests_properties(test_vtk_xml_${mode} PROPERTIES SKIP_RETURN_CODE 77 LABELS readers TIMEOUT 600)
  endforeach()
endif()
