find_package(cmocka REQUIRED)

set(EGK_TEST_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "The paper's datasets (PLOT3D)")

# A CMocka test: the test itself (label cmocka) and its valgrind memcheck twin memcheck_NAME (label
# valgrind, run by check.sh step 3; `ctest -LE valgrind` leaves them out). Extra environment entries
# may follow ENVIRONMENT.
find_program(EGK_VALGRIND valgrind)
function(egk_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 test "" "" "ENVIRONMENT")
  add_executable(${name} ${test_UNPARSED_ARGUMENTS})
  target_include_directories(${name} PRIVATE ${CMOCKA_INCLUDE_DIR})
  target_link_libraries(${name} PRIVATE ${CMOCKA_LIBRARIES})
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-format-truncation)
  set(environment "EGK_DATA_DIR=${EGK_TEST_DATA_DIR};EGK_CLI=$<TARGET_FILE:egk_cli>;EGK_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/${name}.tmp")
  list(APPEND environment ${test_ENVIRONMENT})
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/${name}.tmp)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "${environment}" SKIP_RETURN_CODE 77 LABELS cmocka)
  if(EGK_VALGRIND AND NOT EGK_SANITIZE)
    add_test(NAME memcheck_${name}
             COMMAND ${EGK_VALGRIND} --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite
                     --show-leak-kinds=definite --suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/valgrind.supp
                     --gen-suppressions=all $<TARGET_FILE:${name}>)
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/memcheck_${name}.tmp)
    string(REPLACE "${name}.tmp" "memcheck_${name}.tmp" memcheck_environment "${environment}")
    set_tests_properties(memcheck_${name} PROPERTIES ENVIRONMENT "${memcheck_environment};EGK_UNDER_VALGRIND=1"
                         SKIP_RETURN_CODE 77 LABELS valgrind TIMEOUT 1800)
  endif()
endfunction()

# C++ unit tests of impl/
egk_add_test(test_core test_core.cpp)
target_link_libraries(test_core PRIVATE egk_impl)

egk_add_test(test_reconstruct test_reconstruct.cpp)
target_link_libraries(test_reconstruct PRIVATE egk_impl)

# Tests through the C ABI
egk_add_test(test_fit test_fit.c)
target_link_libraries(test_fit PRIVATE egk m)
egk_add_test(test_scattered test_scattered.c)
target_link_libraries(test_scattered PRIVATE egk m)
egk_add_test(test_plugins test_plugins.c)
target_link_libraries(test_plugins PRIVATE egk m)
egk_add_test(test_datasets test_datasets.c)
target_link_libraries(test_datasets PRIVATE egk m)
egk_add_test(test_cli test_cli.c)
target_link_libraries(test_cli PRIVATE m)
add_dependencies(test_cli egk_cli)

# The egk program against bad input (tests/cli_bad_inputs.sh): each case under a 10 s and 1 GiB cap. The
# sanitizers' shadow memory needs far more address space, so those builds keep the time cap only.
set(cli_bad_inputs_caps "")
if(EGK_SANITIZE)
  set(cli_bad_inputs_caps "EGK_CAP_SECONDS=60;EGK_CAP_MEMORY_KB=0")
endif()
add_test(NAME test_cli_bad_inputs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_bad_inputs.sh $<TARGET_FILE:egk_cli>
                                          ${CMAKE_CURRENT_BINARY_DIR}/test_cli_bad_inputs.tmp)
set_tests_properties(test_cli_bad_inputs PROPERTIES ENVIRONMENT "${cli_bad_inputs_caps}" LABELS cli)
if(EGK_VALGRIND AND NOT EGK_SANITIZE)
  add_test(NAME memcheck_cli_bad_inputs COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_bad_inputs.sh $<TARGET_FILE:egk_cli>
                                                ${CMAKE_CURRENT_BINARY_DIR}/memcheck_cli_bad_inputs.tmp)
  set(wrapper "${EGK_VALGRIND} -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite --show-leak-kinds=definite --suppressions=${CMAKE_CURRENT_SOURCE_DIR}/sanitizers/valgrind.supp")
  set_tests_properties(memcheck_cli_bad_inputs PROPERTIES
    ENVIRONMENT "EGK_CLI_WRAPPER=${wrapper};EGK_CAP_SECONDS=300;EGK_CAP_MEMORY_KB=0" LABELS valgrind TIMEOUT 3600)
endif()

# The datasets' kernels, bit for bit (tests/pinned/kernels.sha256). Release build only: the pin is of the
# build setup.sh makes.
if(NOT EGK_SANITIZE)
  add_test(NAME test_kernels_pinned COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/kernels_pinned.sh $<TARGET_FILE:egk_cli>
                                            ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/test_kernels_pinned.tmp)
  set_tests_properties(test_kernels_pinned PROPERTIES SKIP_RETURN_CODE 77 LABELS cli)
endif()

# docs/cli.md lists each command's flags exactly as the program's flag table does.
add_test(NAME test_cli_help COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_help_check.sh $<TARGET_FILE:egk_cli>
                                    ${CMAKE_SOURCE_DIR}/docs/cli.md)
set_tests_properties(test_cli_help PROPERTIES LABELS cli)

# The plugin ABI check: dummy plugins (dummy_plugin.c built with DUMMY_<KIND>), each into the folder given.
function(egk_dummy_plugin kind folder)
  add_library(egk_plugin_dummy_${kind} MODULE dummy_plugin.c)
  target_compile_definitions(egk_plugin_dummy_${kind} PRIVATE DUMMY_$<UPPER_CASE:${kind}>)
  target_link_libraries(egk_plugin_dummy_${kind} PRIVATE egk)
  set_target_properties(egk_plugin_dummy_${kind} PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/dummy_plugins_${folder})
endfunction()
# A good plugin, beside it one as egk 0.2 built them and one with a kernel reader; the wrong-ABI one alone.
foreach(kind good old kernels)
  egk_dummy_plugin(${kind} good)
endforeach()
# Descriptors that lie (a count without an array, a garbage count) sit beside the wrong-ABI plugin.
foreach(kind bad nullreaders hugecount)
  egk_dummy_plugin(${kind} bad)
endforeach()
# ABI 3 descriptors whose struct_size is wrong, in a folder of their own.
foreach(kind badsize zerosize)
  egk_dummy_plugin(${kind} size)
endforeach()
# The wrong-ABI plugin's folder comes first: were it not refused, its "dummy" reader would shadow the good one.
egk_add_test(test_plugin_abi test_plugin_abi.c ENVIRONMENT
  "EGK_PLUGIN_PATH=${CMAKE_CURRENT_BINARY_DIR}/dummy_plugins_bad:${CMAKE_CURRENT_BINARY_DIR}/dummy_plugins_size:${CMAKE_CURRENT_BINARY_DIR}/dummy_plugins_good")
target_link_libraries(test_plugin_abi PRIVATE egk)
add_dependencies(test_plugin_abi egk_plugin_dummy_good egk_plugin_dummy_bad egk_plugin_dummy_nullreaders
                 egk_plugin_dummy_hugecount egk_plugin_dummy_old egk_plugin_dummy_kernels egk_plugin_dummy_badsize
                 egk_plugin_dummy_zerosize)

find_package(PNG REQUIRED)
egk_add_test(test_eval test_eval.c)
target_link_libraries(test_eval PRIVATE egk PNG::PNG m)
add_dependencies(test_eval egk_cli)

egk_add_test(test_render test_render.c)
target_link_libraries(test_render PRIVATE egk m)

if(TARGET egk_plugin_vdb)
  egk_add_test(test_vdb test_vdb.cpp)
  target_link_libraries(test_vdb PRIVATE egk OpenVDB::openvdb)
  set_target_properties(test_vdb PROPERTIES CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)
  add_dependencies(test_vdb egk_plugin_vdb)
endif()

if(TARGET egk_plugin_gltf)
  egk_add_test(test_gltf test_gltf.cpp)
  target_link_libraries(test_gltf PRIVATE egk TinyGLTF::TinyGLTF)
  target_include_directories(test_gltf PRIVATE ${EGK_STB_INCLUDE_DIRS})
  add_dependencies(test_gltf egk_plugin_gltf)
endif()

if(TARGET egk_plugin_gltf)
  add_test(NAME test_gltf_validator
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/gltf_validator.sh $<TARGET_FILE:egk_cli>
                   ${CMAKE_BINARY_DIR}/node/node_modules ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  # three.js's GLTFLoader parses the KHR_gaussian_splatting glb (setup.sh installs three into build/node).
  add_test(NAME test_gltf_threejs
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/gltf_threejs.sh $<TARGET_FILE:egk_cli>
                   ${CMAKE_BINARY_DIR}/node/node_modules ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(test_gltf_threejs PROPERTIES LABELS gltf)
endif()

# Real client: Debian's Blender imports the glb and the vdb and renders them (setup.sh installs it).
if(TARGET egk_plugin_gltf AND TARGET egk_plugin_vdb)
  add_test(NAME test_blender
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/blender_check.sh $<TARGET_FILE:egk_cli> ${EGK_TEST_DATA_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR})
endif()

# Real client: the Blender add-on, through the Python package of the build tree (build/python).
if(TARGET egk_plugin_gltf AND TARGET egk_plugin_vdb AND TARGET egk_blender_addon AND NOT EGK_SANITIZE)
  add_test(NAME test_blender_addon
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/blender_addon_check.sh $<TARGET_FILE:egk_cli>
                   ${CMAKE_BINARY_DIR}/share/egk/blender/egk_importer.zip ${CMAKE_BINARY_DIR}/python
                   ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/blender_addon)
  set_tests_properties(test_blender_addon PROPERTIES LABELS "python;blender")
endif()

# Embedding: value updates, warm starts, ghost (halo) points.
egk_add_test(test_embedding test_embedding.c)
target_link_libraries(test_embedding PRIVATE egk m)

# MPI: the examples/mpi run on 1, 2 and 3 ranks against each other (setup.sh installs OpenMPI).
if(TARGET egk_mpi_example AND TARGET egk_plugin_vdb)
  add_executable(mpi_compare mpi_compare.cpp)
  target_link_libraries(mpi_compare PRIVATE OpenVDB::openvdb)
  set_target_properties(mpi_compare PROPERTIES CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)
  add_test(NAME test_mpi
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi_check.sh $<TARGET_FILE:egk_cli> $<TARGET_FILE:egk_mpi_example>
                   $<TARGET_FILE:mpi_compare> ${CMAKE_CURRENT_BINARY_DIR}/mpi)
  set_tests_properties(test_mpi PROPERTIES TIMEOUT 1200)
  if(EGK_SANITIZE MATCHES "address")
    # OpenMPI keeps allocations (some in components it dlclose()s, so no suppression can name them):
    # leak checking is off for this test only; every other test checks leaks.
    set_tests_properties(test_mpi PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0:verify_asan_link_order=0")
  endif()
endif()

# In situ: examples/insitu writes a VDB sequence that Blender imports as one (setup.sh installs Blender).
if(TARGET egk_plugin_vdb)
  add_test(NAME test_insitu COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/insitu_check.sh $<TARGET_FILE:egk_insitu_example>
                                    ${CMAKE_CURRENT_BINARY_DIR}/insitu)
endif()

# Fortran: the module's example against the C API for the same input.
if(TARGET egk_fortran_example)
  add_executable(fortran_compare fortran_compare.c)
  target_link_libraries(fortran_compare PRIVATE egk m)
  add_test(NAME test_fortran COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fortran_check.sh
                                     $<TARGET_FILE:egk_fortran_example> $<TARGET_FILE:fortran_compare>
                                     ${CMAKE_CURRENT_BINARY_DIR}/fortran)
endif()

# The ABI lock: pinned enum values and struct sizes (compile time), the exported-symbol list, the SONAME.
egk_add_test(test_abi_layout test_abi_layout.c)
target_link_libraries(test_abi_layout PRIVATE egk)
# A consumer compiled against the frozen 0.2 header runs against this library.
egk_add_test(test_abi_old_consumer test_abi_old_consumer.c)
target_include_directories(test_abi_old_consumer BEFORE PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/abi/egk-0.2)
target_link_libraries(test_abi_old_consumer PRIVATE egk m)
add_test(NAME test_abi_symbols COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/abi_check.sh $<TARGET_FILE:egk>
                                       ${CMAKE_CURRENT_SOURCE_DIR}/abi/egk.symbols ${CMAKE_SOURCE_DIR}/capi/include/egk
                                       ${PROJECT_VERSION_MAJOR})

# The installed package: cmake --install to a temporary prefix, then C (find_package) and Fortran
# (pkg-config) consumers outside the tree.
if(TARGET egk_fortran)
  add_test(NAME test_install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_check.sh ${CMAKE_BINARY_DIR}
                                     ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install)
endif()

# The bad-input table: every row of docs/errors.md is a case; only the wrong-ABI dummy plugin is on the path.
egk_add_test(test_errors test_errors.c ENVIRONMENT
  "EGK_PLUGIN_PATH=${CMAKE_CURRENT_BINARY_DIR}/dummy_plugins_bad" "EGK_ERRORS_DOC=${CMAKE_SOURCE_DIR}/docs/errors.md")
target_link_libraries(test_errors PRIVATE egk m)
add_dependencies(test_errors egk_plugin_dummy_bad egk_plugin_dummy_nullreaders egk_plugin_dummy_hugecount)

# egk_ensemble_load with the kernel CSV reader: exports read back bit for bit, hostile files refused.
egk_add_test(test_kernel_load test_kernel_load.c)
target_link_libraries(test_kernel_load PRIVATE egk m)
add_dependencies(test_kernel_load egk_plugin_csv_kernels egk_plugin_csv_kernels_reader)

# The same from Fortran (module egk's egk_f_ensemble_load).
if(TARGET egk_fortran)
  add_executable(test_fortran_load test_fortran_load.f90)
  target_link_libraries(test_fortran_load PRIVATE egk_fortran)
  set_target_properties(test_fortran_load PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
  add_dependencies(test_fortran_load egk_plugin_csv_kernels egk_plugin_csv_kernels_reader)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/test_fortran_load.tmp)
  add_test(NAME test_fortran_load COMMAND test_fortran_load ${CMAKE_CURRENT_BINARY_DIR}/test_fortran_load.tmp)
endif()

# Two contexts fitting concurrently from two threads (check.sh also runs it under ThreadSanitizer).
egk_add_test(test_threads test_threads.c)
target_link_libraries(test_threads PRIVATE egk Threads::Threads m)

# The fuzz targets' seed corpora and the inputs of past findings (tests/fuzz/regressions), replayed
# without libFuzzer in every build (cmake -DEGK_FUZZ=ON builds the fuzzers themselves: tests/fuzz/).
set(fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR}/fuzz)
foreach(format plot3d csv vtk vtu cgns exodus)
  add_executable(replay_${format} ${fuzz_dir}/fuzz_reader.c ${fuzz_dir}/replay_main.c)
  target_compile_definitions(replay_${format} PRIVATE EGK_FUZZ_FORMAT="${format}")
  target_link_libraries(replay_${format} PRIVATE egk)
  set(inputs ${fuzz_dir}/corpus/${format})
  if(EXISTS ${fuzz_dir}/regressions/${format})
    list(APPEND inputs ${fuzz_dir}/regressions/${format})
  endif()
  add_test(NAME test_fuzz_replay_${format} COMMAND replay_${format} ${inputs})
endforeach()
target_compile_definitions(replay_vtu PRIVATE EGK_FUZZ_READER="vtk_xml" EGK_FUZZ_POINTS_PER_BYTE=131073)
if(TARGET egk_plugin_vdb)
  add_executable(replay_merge ${fuzz_dir}/fuzz_merge.c ${fuzz_dir}/replay_main.c)
  target_link_libraries(replay_merge PRIVATE egk)
  add_dependencies(replay_merge egk_plugin_vdb)
  add_test(NAME test_fuzz_replay_merge COMMAND replay_merge ${fuzz_dir}/corpus/merge ${fuzz_dir}/regressions/merge)
endif()
add_executable(replay_kernels ${fuzz_dir}/fuzz_kernels.c ${fuzz_dir}/replay_main.c)
target_link_libraries(replay_kernels PRIVATE egk m)
add_dependencies(replay_kernels egk_plugin_csv_reader egk_plugin_csv_kernels_reader)
add_test(NAME test_fuzz_replay_kernels COMMAND replay_kernels ${fuzz_dir}/corpus/kernels ${fuzz_dir}/regressions/kernels)
add_executable(replay_fit ${fuzz_dir}/fuzz_fit.c ${fuzz_dir}/replay_main.c)
target_link_libraries(replay_fit PRIVATE egk m)
add_test(NAME test_fuzz_replay_fit COMMAND replay_fit ${fuzz_dir}/corpus/fit ${fuzz_dir}/regressions/fit)

# The renderers with the kernels' first-order terms (the reconstruction contract), against quadrature.
egk_add_test(test_render_terms test_render_terms.cpp)
target_link_libraries(test_render_terms PRIVATE egk_impl)

# The X-ray clipped to the mesh: boundary, watertight per-pixel intervals, against quadrature.
egk_add_test(test_render_domain test_render_domain.cpp)
target_link_libraries(test_render_domain PRIVATE egk_impl)

# The resampler with the kernels' first-order terms (the reconstruction contract): linear fields, one
# kernel in closed form, the density against reconstruct_at (a synthetic fit; the Blunt Fin via the C API).
egk_add_test(test_field_terms test_field_terms.cpp)
target_link_libraries(test_field_terms PRIVATE egk egk_impl)

# Real client: Debian's ParaView 5.11 (pvbatch under xvfb-run; setup.sh installs it) runs the Tensor Glyph
# and Point Gaussian recipes of docs/plugins.md on the .vtu and .vtk, checks the glyphs' bounds and renders.
if(TARGET egk_plugin_vtk_kernels)
  add_test(NAME test_paraview
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/paraview_check.sh $<TARGET_FILE:egk_cli> ${EGK_TEST_DATA_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/paraview ${CMAKE_SOURCE_DIR}/docs/plugins.md)
endif()

# Real client: the ParaView plugin in pvbatch, through the Python package of the build tree.
if(TARGET egk_plugin_vtk_kernels AND NOT EGK_SANITIZE)
  add_test(NAME test_paraview_plugin
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/paraview_plugin_check.sh $<TARGET_FILE:egk_cli>
                   ${CMAKE_BINARY_DIR}/share/egk/paraview/egk_paraview_plugin.xml ${CMAKE_BINARY_DIR}/python
                   ${EGK_TEST_DATA_DIR} ${CMAKE_CURRENT_BINARY_DIR}/paraview_plugin)
  set_tests_properties(test_paraview_plugin PROPERTIES LABELS "python;paraview")
endif()

# Interpreters (python3, Blender, pvbatch) are not instrumented. In an ASan build the Python package's
# test preloads the ASan runtime, which the instrumented libegk needs loaded first (no leak check there:
# the interpreter keeps its own memory at exit); the Blender and ParaView client tests above run in the
# plain build only.
set(EGK_INTERPRETER_ENVIRONMENT "")
if(EGK_SANITIZE MATCHES "address")
  # libstdc++ right after the runtime: ASan's __cxa_throw interceptor finds the real one at start-up only.
  execute_process(COMMAND ${CMAKE_C_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE egk_asan_runtime
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  execute_process(COMMAND ${CMAKE_C_COMPILER} -print-file-name=libstdc++.so.6 OUTPUT_VARIABLE egk_libstdcxx
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(EGK_INTERPRETER_ENVIRONMENT
      "LD_PRELOAD=${egk_asan_runtime}:${egk_libstdcxx};ASAN_OPTIONS=detect_leaks=0:verify_asan_link_order=0")
endif()

# Tests of the reader plugins with their own dependencies, and of the Python package: one file each.
foreach(part readers_vtk_xml readers_cgns readers_exodus readers_plot3d python)
  include(${CMAKE_CURRENT_SOURCE_DIR}/${part}.cmake OPTIONAL)
endforeach()
