# Runs the dwplan command-line tool as a user would. Arguments: DWPLAN, WORK, SOURCE_DIR.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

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

function(expect_files dir)
  foreach(f ${ARGN})
    if(NOT EXISTS ${dir}/${f})
      message(FATAL_ERROR "dwplan did not write ${dir}/${f}")
    endif()
  endforeach()
endfunction()

# --help works on the tool and on every subcommand.
run_dwplan(0 out err --help)
expect_contains("${out}" "chain" "dwplan --help")
foreach(sub chain tree plan)
  run_dwplan(0 out err ${sub} --help)
  expect_contains("${out}" "--out" "dwplan ${sub} --help")
  expect_contains("${out}" "--threads" "dwplan ${sub} --help")
endforeach()

# A small fractal chain: all files written, summary.json consistent with P.mtx.
run_dwplan(0 out err chain --world fractal --depth 1 --samples-per-room 60 --out ${WORK}/small)
expect_files(${WORK}/small states.csv density.csv P.mtx labels.csv summary.json)
file(READ ${WORK}/small/summary.json summary)
string(JSON states GET "${summary}" chain states)
string(JSON nnz GET "${summary}" chain nnz)
if(NOT states EQUAL 300)
  message(FATAL_ERROR "summary.json: states = ${states}, expected 5 rooms x 60 = 300")
endif()
file(STRINGS ${WORK}/small/P.mtx mtx LIMIT_COUNT 2)
list(GET mtx 1 size_line)
if(NOT size_line STREQUAL "300 300 ${nnz}")
  message(FATAL_ERROR "P.mtx size line '${size_line}' disagrees with summary nnz ${nnz}")
endif()

# Bad input: a clear error naming the problem, exit code 2, and no summary.json left behind.
run_dwplan(2 out err chain --world ${WORK}/missing.json --out ${WORK}/bad1)
expect_contains("${err}" "missing.json" "missing world file")
if(EXISTS ${WORK}/bad1/summary.json)
  message(FATAL_ERROR "a failed run left summary.json")
endif()
run_dwplan(2 out err chain --world fractal --depth 1 --h -1 --out ${WORK}/bad2)
expect_contains("${err}" "h" "negative h")
expect_contains("${err}" "-1" "negative h")
file(WRITE ${WORK}/points.csv "0.5,0.5\n0.6,zero\n")
run_dwplan(2 out err chain --world fractal --depth 1 --points ${WORK}/points.csv --out ${WORK}/bad3)
expect_contains("${err}" "points.csv:2" "bad points file")
# Tree and plan from the saved chain (the fractal world is regenerated for its goal).
run_dwplan(0 out err tree --chain ${WORK}/small --depth 1 --samples-per-room 60 --out ${WORK}/tree)
file(READ ${WORK}/tree/summary.json tree_summary)
string(JSON tree_levels LENGTH "${tree_summary}" levels)
if(tree_levels LESS 2)
  message(FATAL_ERROR "tree summary has ${tree_levels} levels")
endif()
string(JSON room_in_span GET "${tree_summary}" levels 0 rooms in_span)
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree/tree.dwt --out ${WORK}/plan)
expect_files(${WORK}/plan z.csv v.csv q.csv v_hat_0.csv summary.json)
file(READ ${WORK}/plan/summary.json plan_summary)
string(JSON exact_status GET "${plan_summary}" exact status)
if(NOT exact_status STREQUAL "converged")
  message(FATAL_ERROR "plan: exact solve status ${exact_status}")
endif()
# Level 0 of the planner is the full-resolution problem: its v error must be tiny.
string(JSON rms0 GET "${plan_summary}" levels 0 rms_v_error)
if(rms0 GREATER 1e-6)
  message(FATAL_ERROR "plan: level-0 RMS v error ${rms0} should be ~0")
endif()

# A tree of another chain is refused, naming the fingerprints.
run_dwplan(0 out err chain --world fractal --depth 1 --samples-per-room 60 --seed 2
           --out ${WORK}/other)
run_dwplan(2 out err plan --chain ${WORK}/other --depth 1 --samples-per-room 60 --seed 2
           --tree ${WORK}/tree/tree.dwt --out ${WORK}/bad4)
expect_contains("${err}" "fingerprint" "tree of another chain")

# Task files: errors name the file and the key.
file(WRITE ${WORK}/task.json "{\"regions\": [{\"type\": \"disk\", \"center\": [1.5], \"radius\": 0.3, \"cost\": 0}], \"default_cost\": 1}")
run_dwplan(2 out err plan --chain ${WORK}/small --tree ${WORK}/tree/tree.dwt --task ${WORK}/task.json
           --out ${WORK}/bad5)
expect_contains("${err}" "regions[0].center" "bad task file")
file(WRITE ${WORK}/task2.json "{\"q\": [1, 2, 3]}")
run_dwplan(2 out err plan --chain ${WORK}/small --tree ${WORK}/tree/tree.dwt --task ${WORK}/task2.json
           --out ${WORK}/bad6)
expect_contains("${err}" "300 values" "q of the wrong length")
message(STATUS "cli tests passed")
