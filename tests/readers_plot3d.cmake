# Multi-block and Fortran-record PLOT3D (Blunt Fin rewritten by the test), legacy VTK higher-order cells
# and cell data (files written by VTK's own vtkUnstructuredGridWriter): tests/readers_plot3d.py, one test
# per case. Exit 77 (no Blunt Fin data, no python3-vtk9) is a skip, never a pass.
find_program(EGK_DEBIAN_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(EGK_DEBIAN_PYTHON)
  foreach(case plot3d_one_block plot3d_two_blocks plot3d_iblank vtk_hex20 vtk_quadratic_tetra vtk_cell_data)
    add_test(NAME test_readers_${case}
             COMMAND ${EGK_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/readers_plot3d.py ${case}
                     $<TARGET_FILE:egk_cli> ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/readers_plot3d.tmp/${case})
    set_tests_properties(test_readers_${case} PROPERTIES SKIP_RETURN_CODE 77 LABELS readers TIMEOUT 900)
  endforeach()
endif()
