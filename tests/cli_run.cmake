# The CLI test scripts' shared steps (included by cli_test.cmake and memory_guard_test.cmake).
# run_dwplan(EXPECT_RC OUT_VAR ERR_VAR args...): runs ${DWPLAN} args, fails unless it exits
# EXPECT_RC, returns stdout and stderr. expect_contains(TEXT NEEDLE WHAT): fails unless NEEDLE is
# in TEXT.
function(run_dwplan expect_rc out_var err_var)
  execute_process(COMMAND ${DWPLAN} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err TIMEOUT 300)
  if(NOT rc STREQUAL expect_rc)
    message(FATAL_ERROR "dwplan ${ARGN}: exit ${rc}, expected ${expect_rc}\nstdout:\n${out}\nstderr:\n${err}")
  endif()
  set(${out_var} "${out}" PARENT_SCOPE)
  set(${err_var} "${err}" PARENT_SCOPE)
endfunction()

function(expect_contains text needle what)
  string(FIND "${text}" "${needle}" pos)
  if(pos EQUAL -1)
    message(FATAL_ERROR "${what}: expected to find '${needle}' in:\n${text}")
  endif()
endfunction()
