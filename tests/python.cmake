# The Python package (python/egk) under Debian's pytest: the build tree's copy (build/python), egk's
# program for the files it writes, the Blunt Fin, egk.h for the struct layout; temporary files under the
# test's binary folder. Label python.
find_program(EGK_PYTEST_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(EGK_PYTEST_PYTHON)
  set(egk_pytest_tmp ${CMAKE_CURRENT_BINARY_DIR}/test_python.tmp)
  add_test(NAME test_python
           COMMAND ${EGK_PYTEST_PYTHON} -m pytest -q -p no:cacheprovider --basetemp=${egk_pytest_tmp}
                   ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(test_python PROPERTIES LABELS python TIMEOUT 900 ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;EGK_CLI=$<TARGET_FILE:egk_cli>;EGK_DATA_DIR=${EGK_TEST_DATA_DIR};EGK_INCLUDE_DIR=${CMAKE_SOURCE_DIR}/capi/include;${EGK_INTERPRETER_ENVIRONMENT}")
endif()
