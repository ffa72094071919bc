# The `imulab` Python module: the extension `_imulab` (pybind11) binding the host libraries, and the
# package around it (imulab/), laid out in the build tree as an importable package
# (${CMAKE_CURRENT_BINARY_DIR}/imulab) so that the tests and `pip install .` use the same build.
set(IMULAB_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR}/imulab)
pybind11_add_module(imulab_python MODULE src/module.cpp src/estimator.cpp src/recording.cpp src/analysis.cpp)
set_target_properties(imulab_python PROPERTIES OUTPUT_NAME _imulab LIBRARY_OUTPUT_DIRECTORY ${IMULAB_PYTHON_PACKAGE_DIR})
target_link_libraries(imulab_python PRIVATE imulab::io imulab::hdf5 imulab::estimators imulab::sim imulab::calib
  imulab::analysis imulab::pipeline fmt::fmt)
imulab_warnings(imulab_python)
# The pure-Python part beside the extension.
file(GLOB package_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/imulab/*)
foreach(f IN LISTS package_files)
  get_filename_component(name ${f} NAME)
  configure_file(${f} ${IMULAB_PYTHON_PACKAGE_DIR}/${name} COPYONLY)
endforeach()

if(IMULAB_BUILD_TESTS)
  # The pytest suite, when the interpreter has pytest and numpy (Debian: python3-pytest, python3-numpy).
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE no_pytest
                  OUTPUT_QUIET ERROR_QUIET)
  if(no_pytest EQUAL 0)
    add_test(NAME python_tests
      COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python_tests PROPERTIES LABELS python
      ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1;PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};IMULAB_BIN=$<TARGET_FILE:imulab>;IMULAB_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
    # pip's offline install into a venv, reusing this build (~20 s).
    add_test(NAME python_pip_install
      COMMAND ${CMAKE_COMMAND} -DPYTHON=${Python_EXECUTABLE} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
              -DBUILD_DIR=${PROJECT_BINARY_DIR} -DVERSION=${PROJECT_VERSION} -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/pip_install.cmake)
    set_tests_properties(python_pip_install PROPERTIES LABELS python)
  else()
    message(STATUS "imulab: no pytest or numpy for ${Python_EXECUTABLE}: the Python tests are not registered")
  endif()
endif()
