# `pip install .` from the clone, offline (--no-index), into a fresh virtual environment that sees
# Debian's numpy (--system-site-packages), reusing this build's folder; then `import imulab` from
# elsewhere must give the project's version. cmake -P with -DPYTHON= -DSOURCE_DIR= -DBUILD_DIR=
# -DVERSION=.
cmake_minimum_required(VERSION 3.25)
set(venv ${BUILD_DIR}/python/pip-test-venv)
file(REMOVE_RECURSE ${venv})
execute_process(COMMAND ${PYTHON} -m venv --system-site-packages ${venv} RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "python3 -m venv failed (Debian: python3-venv):\n${err}")
endif()
execute_process(COMMAND ${venv}/bin/pip install --no-index --no-cache-dir ${SOURCE_DIR}
                        --config-settings build-dir=${BUILD_DIR}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "pip install ${SOURCE_DIR} failed:\n${out}\n${err}")
endif()
execute_process(COMMAND ${venv}/bin/python -c "import imulab; print(imulab.__version__, imulab.__file__)"
                WORKING_DIRECTORY ${venv} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err
                OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT rc EQUAL 0 OR NOT out MATCHES "^${VERSION} ${venv}/")
  message(FATAL_ERROR "the installed module: '${out}' (want ${VERSION} from ${venv}):\n${err}")
endif()
file(REMOVE_RECURSE ${venv})
message(STATUS "pip installed imulab ${out}")
