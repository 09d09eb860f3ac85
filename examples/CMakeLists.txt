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
