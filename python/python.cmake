# The Python package egk (python/egk: pure Python over libegk's C ABI through ctypes).
# Build tree: build/python/egk is a copy of the package whose _config.py names build/lib, so that
#   PYTHONPATH=build/python /usr/bin/python3 -c 'import egk'
# works after a build. Install: <prefix>/${EGK_PYTHON_INSTALL_DIR}/egk, with a _config.py that names the
# installed libegk relative to the package. The default folder is Debian's layout (Debian's python3 reads
# /usr/lib/python3/dist-packages and /usr/local/lib/python3.X/dist-packages): lib/python3/dist-packages
# for the prefix /usr, lib/python3.X/dist-packages (X of /usr/bin/python3) for any other prefix.
find_program(EGK_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT EGK_PYTHON3)
  find_program(EGK_PYTHON3 python3)
endif()
set(egk_python_version "3")
if(EGK_PYTHON3)
  execute_process(COMMAND ${EGK_PYTHON3} -c "import sys; print('%d.%d' % sys.version_info[:2])"
                  OUTPUT_VARIABLE egk_python_version OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE egk_python_result)
  if(NOT egk_python_result EQUAL 0)
    set(egk_python_version "3")
  endif()
endif()
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(egk_python_default_dir lib/python3/dist-packages)
else()
  set(egk_python_default_dir lib/python${egk_python_version}/dist-packages)
endif()
set(EGK_PYTHON_INSTALL_DIR ${egk_python_default_dir} CACHE STRING
    "Where the Python package egk is installed, relative to the prefix")

file(GLOB egk_python_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/python/egk/*.py)
set(egk_python_build_dir ${CMAKE_BINARY_DIR}/python/egk)
foreach(source IN LISTS egk_python_sources)
  get_filename_component(name ${source} NAME)
  configure_file(${source} ${egk_python_build_dir}/${name} COPYONLY)
endforeach()
set(egk_library_name libegk.so.${PROJECT_VERSION_MAJOR})
set(EGK_PYTHON_LIBRARY_NAME ${egk_library_name})
set(EGK_PYTHON_LIBRARY_DIR ${CMAKE_LIBRARY_OUTPUT_DIRECTORY})
configure_file(${CMAKE_SOURCE_DIR}/python/_config.py.in ${egk_python_build_dir}/_config.py @ONLY)
# The installed package finds the installed library by the path from its folder to the libdir.
file(RELATIVE_PATH EGK_PYTHON_LIBRARY_DIR /prefix/${EGK_PYTHON_INSTALL_DIR}/egk /prefix/${CMAKE_INSTALL_LIBDIR})
configure_file(${CMAKE_SOURCE_DIR}/python/_config.py.in ${CMAKE_BINARY_DIR}/python-install/_config.py @ONLY)
install(FILES ${egk_python_sources} ${CMAKE_BINARY_DIR}/python-install/_config.py
        DESTINATION ${EGK_PYTHON_INSTALL_DIR}/egk)

# The C side of the binding's overhead benchmark (examples/bench/python_overhead.py); not a test.
if(EGK_BUILD_EXAMPLES)
  add_executable(egk_python_overhead ${CMAKE_SOURCE_DIR}/examples/bench/python_overhead.c)
  target_link_libraries(egk_python_overhead PRIVATE egk)
  set_target_properties(egk_python_overhead PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")
endif()
