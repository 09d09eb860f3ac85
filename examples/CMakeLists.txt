# The egk program and the examples: written against the public C API only.
find_package(PNG REQUIRED)
add_executable(egk_cli egk/main.c egk/demo_data.c egk/eval.c egk/render.c egk/png_slice.c)
set_target_properties(egk_cli PROPERTIES OUTPUT_NAME egk)
target_link_libraries(egk_cli PRIVATE egk PNG::PNG m)
target_compile_options(egk_cli PRIVATE -Wall -Wextra)
set_target_properties(egk_cli PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib" INSTALL_RPATH "$ORIGIN/../lib")
install(TARGETS egk_cli RUNTIME DESTINATION bin)

# The fit-time benchmark (docs/benchmarks.md); not a test.
add_executable(egk_bench bench/bench.c)
target_link_libraries(egk_bench PRIVATE egk)
set_target_properties(egk_bench PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
