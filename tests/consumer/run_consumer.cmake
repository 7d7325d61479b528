# Installs the build tree into WORK/prefix, then configures, builds and runs tests/consumer and,
# when EXAMPLES_DIR is given, the user's examples (examples/CMakeLists.txt) against that prefix:
# fractal_pipeline on the world file WORLD, and kronecker_model.
file(REMOVE_RECURSE ${WORK})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${WORK}/prefix
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "install failed: ${rc}")
endif()

# consumer_project(NAME SOURCE): configure and build SOURCE in WORK/NAME against the prefix.
function(consumer_project name source)
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${source} -B ${WORK}/${name}
                          -DCMAKE_PREFIX_PATH=${WORK}/prefix -DCMAKE_BUILD_TYPE=Release
                  RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "${name} configure failed: ${rc}")
  endif()
  execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK}/${name} RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "${name} build failed: ${rc}")
  endif()
endfunction()

# consumer_run(PROGRAM ARGS...): run an installed-package program; a nonzero exit fails.
function(consumer_run program)
  execute_process(COMMAND ${program} ${ARGN} RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "${program} failed: ${rc}")
  endif()
endfunction()

consumer_project(build ${SOURCE_DIR})
consumer_run(${WORK}/build/consumer)
if(EXAMPLES_DIR)
  consumer_project(examples ${EXAMPLES_DIR})
  consumer_run(${WORK}/examples/fractal_pipeline ${WORLD})
  consumer_run(${WORK}/examples/kronecker_model)
endif()
