cmake_minimum_required(VERSION 3.20)
project(egk VERSION 0.3.0 LANGUAGES C CXX)
include(GNUInstallDirs)
# egk.h carries the same version (EGK_VERSION_MAJOR/MINOR/PATCH): refuse to build if they drift apart.
file(STRINGS capi/include/egk/egk.h egk_version_lines REGEX "^#define EGK_VERSION_(MAJOR|MINOR|PATCH) ")
string(REGEX REPLACE "[^;]*MAJOR ([0-9]+);[^;]*MINOR ([0-9]+);[^;]*PATCH ([0-9]+)" "\\1.\\2.\\3" egk_header_version
       "${egk_version_lines}")
if(NOT egk_header_version STREQUAL PROJECT_VERSION)
  message(FATAL_ERROR "egk.h says version ${egk_header_version}, CMakeLists.txt ${PROJECT_VERSION}")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_C_STANDARD 99)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_C_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)

option(EGK_BUILD_TESTS "Build the test suite" ON)
option(EGK_BUILD_EXAMPLES "Build the egk program and examples" ON)
# Sanitizer builds (docs/reliability.md): EGK_SANITIZE=address,undefined or thread instruments everything
# built here; EGK_FUZZ=ON (clang only) adds libFuzzer coverage and builds the targets in tests/fuzz/.
set(EGK_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined or thread")
option(EGK_FUZZ "Build the libFuzzer targets (clang; implies address,undefined)" OFF)
if(EGK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang" OR NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "EGK_FUZZ needs clang: CC=clang CXX=clang++ cmake -DEGK_FUZZ=ON ...")
  endif()
  if(NOT EGK_SANITIZE)
    set(EGK_SANITIZE "address,undefined")
  endif()
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=fuzzer-no-link>)
endif()
if(EGK_SANITIZE)
  # Every UBSan finding is an error (no recovery), so a test that triggers one fails.
  add_compile_options(-fsanitize=${EGK_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${EGK_SANITIZE})
endif()

# Build tree layout mirrors the install: bin/egk, lib/libegk.so, lib/egk/plugins/egk_plugin_*.so
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(EGK_PLUGIN_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib/egk/plugins)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(CGAL REQUIRED)
find_package(TBB REQUIRED)  # CGAL's parallel Delaunay insertion (impl/triangulation.cpp)
include(CGAL_TBB_support)
find_package(NLopt REQUIRED)
find_package(Threads REQUIRED)

# --- impl/: the C++ core (the only room that includes CGAL) ---------------------------------------
add_library(egk_impl STATIC
  impl/geometry.cpp impl/ellipsoid_distance.cpp impl/triangulation.cpp impl/guides.cpp
  impl/pca.cpp impl/energy.cpp impl/minimize.cpp impl/parallel.cpp impl/pipeline.cpp impl/ghosts.cpp impl/neighbours.cpp impl/hull.cpp
  impl/evaluate.cpp impl/refine.cpp impl/render.cpp impl/transfer.cpp impl/output_file.cpp
  impl/settings.cpp impl/reconstruct.cpp impl/sampling.cpp impl/ray_domain.cpp)
target_include_directories(egk_impl PUBLIC ${CMAKE_SOURCE_DIR}/impl)
target_link_libraries(egk_impl PUBLIC Eigen3::Eigen PRIVATE CGAL::CGAL CGAL::TBB_support NLopt::nlopt Threads::Threads)
target_compile_options(egk_impl PRIVATE -Wall -Wextra)
# The batched distance solver must round exactly like the one-query path (tested bit for bit): no fused
# multiply-adds that either path might get and the other not (GCC contracts by default where FMA exists).
# -Wno-psabi: its 32-byte vectors never cross a function boundary (all inlined into the AVX2 clone).
set_source_files_properties(impl/ellipsoid_distance.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-Wno-psabi")

# --- capi/: libegk.so, the stable C ABI ------------------------------------------------------------
add_library(egk SHARED capi/egk_capi.cpp capi/last_error.cpp plugins/loader.cpp)
target_include_directories(egk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/capi/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(egk PRIVATE egk_impl ${CMAKE_DL_LIBS} Threads::Threads)
target_compile_options(egk PRIVATE -Wall -Wextra)
set_target_properties(egk PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_link_options(egk PRIVATE "-Wl,--version-script=${CMAKE_SOURCE_DIR}/capi/egk.map")
if(NOT EGK_SANITIZE)  # sanitizer runtimes resolve in the executable (clang links them there only)
  target_link_options(egk PRIVATE "-Wl,--no-undefined")
endif()
set_property(TARGET egk APPEND PROPERTY LINK_DEPENDS ${CMAKE_SOURCE_DIR}/capi/egk.map)

# --- plugins/ and exporters/: shared objects that use the public API only -------------------------
function(egk_add_plugin name)
  add_library(egk_plugin_${name} MODULE ${ARGN})
  set_target_properties(egk_plugin_${name} PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${EGK_PLUGIN_OUTPUT_DIRECTORY})
  target_link_libraries(egk_plugin_${name} PRIVATE egk)
  target_compile_options(egk_plugin_${name} PRIVATE -Wall -Wextra)
  install(TARGETS egk_plugin_${name} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/egk/plugins)
endfunction()
egk_add_plugin(plot3d plugins/read_plot3d.cpp)
egk_add_plugin(csv_reader plugins/read_csv.cpp)
egk_add_plugin(csv_kernels exporters/write_csv.cpp)
egk_add_plugin(ply_3dgs exporters/write_ply.cpp)
egk_add_plugin(vtk_kernels exporters/write_vtk.cpp)
egk_add_plugin(vtk_reader plugins/read_vtk.cpp)
egk_add_plugin(csv_kernels_reader plugins/read_kernels_csv.cpp)
# Readers that need a library of their own: each in its room, with its CMake file beside it.
foreach(room vtk_xml cgns exodus)
  include(plugins/${room}.cmake OPTIONAL)
endforeach()

# The OpenVDB exporter: the only room that includes OpenVDB (Debian: libopenvdb-dev, libboost-iostreams-dev).
option(EGK_WITH_OPENVDB "Build the OpenVDB exporter" ON)
if(EGK_WITH_OPENVDB)
  # OpenVDB ships its FindOpenVDB.cmake module (Debian: lib/<multiarch>/cmake/OpenVDB), not a config file.
  find_file(EGK_FIND_OPENVDB_MODULE FindOpenVDB.cmake
            PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB lib64/cmake/OpenVDB)
  if(EGK_FIND_OPENVDB_MODULE)
    get_filename_component(egk_openvdb_module_dir ${EGK_FIND_OPENVDB_MODULE} DIRECTORY)
    list(APPEND CMAKE_MODULE_PATH ${egk_openvdb_module_dir})
  endif()
  find_package(OpenVDB)
  if(OpenVDB_FOUND)
    # The plugin holds the descriptor; the exporter, which links OpenVDB, is egk_vdb_openvdb.so beside it,
    # loaded on the first vdb write or merge (start-up does not pay for OpenVDB).
    egk_add_plugin(vdb exporters/vdb_plugin.cpp)
    target_link_libraries(egk_plugin_vdb PRIVATE ${CMAKE_DL_LIBS})
    add_library(egk_vdb_openvdb MODULE exporters/write_vdb.cpp)
    set_target_properties(egk_vdb_openvdb PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${EGK_PLUGIN_OUTPUT_DIRECTORY})
    target_link_libraries(egk_vdb_openvdb PRIVATE egk OpenVDB::openvdb)
    target_compile_options(egk_vdb_openvdb PRIVATE -Wall -Wextra)
    install(TARGETS egk_vdb_openvdb LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/egk/plugins)
    add_dependencies(egk_plugin_vdb egk_vdb_openvdb)
    # OpenVDB's grid templates must keep default visibility: instantiated hidden inside a plugin they make
    # openvdb::initialize() crash (seen with Debian 12's OpenVDB 10).
    set_target_properties(egk_vdb_openvdb PROPERTIES CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)
  else()
    message(WARNING "OpenVDB not found: the vdb exporter is not built (run ./setup.sh)")
  endif()
endif()

# stb (tinygltf's image headers; Debian: libstb-dev) is found through its pkg-config file.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(EGK_STB QUIET stb)
endif()

# The glTF exporter: the only room that includes tinygltf (Debian: libtinygltf-dev, a shared library).
find_package(TinyGLTF QUIET)
if(TinyGLTF_FOUND)
  egk_add_plugin(gltf exporters/write_gltf.cpp)
  target_link_libraries(egk_plugin_gltf PRIVATE TinyGLTF::TinyGLTF)
  target_include_directories(egk_plugin_gltf PRIVATE ${EGK_STB_INCLUDE_DIRS})
else()
  message(WARNING "tinygltf not found: the glb exporter is not built (run ./setup.sh)")
endif()

# --- capi/fortran/: module egk (bind(C) interfaces) in libegk_fortran, when gfortran is there --------
include(CheckLanguage)
check_language(Fortran)
if(CMAKE_Fortran_COMPILER)
  enable_language(Fortran)
  add_library(egk_fortran SHARED capi/fortran/egk.f90)
  set_target_properties(egk_fortran PROPERTIES
    Fortran_MODULE_DIRECTORY ${CMAKE_BINARY_DIR}/include/egk/fortran
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  target_include_directories(egk_fortran PUBLIC
    $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/include/egk/fortran>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/egk/fortran>)
  target_link_libraries(egk_fortran PUBLIC egk)
  install(TARGETS egk_fortran EXPORT egkTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(FILES ${CMAKE_BINARY_DIR}/include/egk/fortran/egk.mod DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/egk/fortran)
else()
  message(WARNING "no Fortran compiler: the Fortran module is not built (run ./setup.sh)")
endif()

# --- the installed package: headers, libegk.so.MAJOR, plugins, egk::egk (CMake), egk.pc, egk(1), docs --
install(TARGETS egk EXPORT egkTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY capi/include/egk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT egkTargets NAMESPACE egk:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/egk)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/egkConfig.cmake.in ${CMAKE_BINARY_DIR}/egkConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/egk)
# Fields and functions are only ever appended within a major version (an older consumer keeps working):
# a request for 0.2 is met by 0.3.
write_basic_package_version_file(${CMAKE_BINARY_DIR}/egkConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/egkConfig.cmake ${CMAKE_BINARY_DIR}/egkConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/egk)
# The .pc files are relocatable: prefix is found from the file's own folder (<prefix>/<libdir>/pkgconfig),
# so `cmake --install --prefix P` works without reconfiguring.
set(EGK_PC_PREFIX "\${pcfiledir}/..")
string(REPLACE "/" ";" egk_libdir_parts "${CMAKE_INSTALL_LIBDIR}")
foreach(part IN LISTS egk_libdir_parts)
  string(APPEND EGK_PC_PREFIX "/..")
endforeach()
# egk.pc's Libs end in ${rpath}, -Wl,-rpath,${libdir}, so that `cc app.c $(pkg-config --cflags --libs egk)`
# runs without LD_LIBRARY_PATH or ldconfig; it is empty where libdir is a folder the dynamic loader searches
# by itself (prefix /usr or /, as for a distribution's package). Decided when installing, from the prefix
# installed into (cmake --install --prefix P; DESTDIR does not count). egk-fortran.pc gets it through
# Requires: egk.
set(EGK_PC_RPATH "-Wl,-rpath,\${libdir}")
configure_file(cmake/egk.pc.in ${CMAKE_BINARY_DIR}/egk.pc @ONLY)
set(EGK_PC_RPATH "")
configure_file(cmake/egk.pc.in ${CMAKE_BINARY_DIR}/pkgconfig-loader-default/egk.pc @ONLY)
set(egk_loader_dirs /lib /lib64 /usr/lib /usr/lib64)
if(CMAKE_LIBRARY_ARCHITECTURE)
  list(APPEND egk_loader_dirs /lib/${CMAKE_LIBRARY_ARCHITECTURE} /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE})
endif()
string(CONFIGURE [[
  string(REGEX REPLACE "/+" "/" egk_libdir "${CMAKE_INSTALL_PREFIX}/@CMAKE_INSTALL_LIBDIR@")
  string(REGEX REPLACE "(.)/$" "\\1" egk_libdir "${egk_libdir}")
  list(FIND egk_loader_dirs_ "${egk_libdir}" egk_loader_default)
  set(egk_pc "@CMAKE_BINARY_DIR@/egk.pc")
  if(NOT egk_loader_default EQUAL -1)
    set(egk_pc "@CMAKE_BINARY_DIR@/pkgconfig-loader-default/egk.pc")
  endif()
  file(INSTALL DESTINATION "${CMAKE_INSTALL_PREFIX}/@CMAKE_INSTALL_LIBDIR@/pkgconfig" TYPE FILE FILES "${egk_pc}")
]] egk_install_pc @ONLY)
install(CODE "set(egk_loader_dirs_ \"${egk_loader_dirs}\")\n${egk_install_pc}")
if(TARGET egk_fortran)
  configure_file(cmake/egk-fortran.pc.in ${CMAKE_BINARY_DIR}/egk-fortran.pc @ONLY)
  install(FILES ${CMAKE_BINARY_DIR}/egk-fortran.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endif()
# egk(1), written at build time from the program's own help (examples/egk/make_man.sh).
if(EGK_BUILD_EXAMPLES AND NOT CMAKE_CROSSCOMPILING)
  set(egk_man_page ${CMAKE_BINARY_DIR}/share/man/man1/egk.1)
  add_custom_command(OUTPUT ${egk_man_page}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/share/man/man1
    COMMAND ${CMAKE_SOURCE_DIR}/examples/egk/make_man.sh $<TARGET_FILE:egk_cli> ${egk_man_page} ${CMAKE_INSTALL_LIBDIR}
    DEPENDS egk_cli ${CMAKE_SOURCE_DIR}/examples/egk/make_man.sh
    COMMENT "Writing the egk(1) man page" VERBATIM)
  add_custom_target(egk_man ALL DEPENDS ${egk_man_page})
  install(FILES ${egk_man_page} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()
# The documents, with the images they show; cli.md is the manual the program's usage names
# (share/doc/egk/cli.md: CMAKE_INSTALL_DOCDIR is share/doc/egk unless set otherwise).
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} FILES_MATCHING PATTERN "*.md" PATTERN "*.png")
include(python/python.cmake) # the Python package egk (docs/python.md)

if(EGK_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(EGK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(EGK_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
