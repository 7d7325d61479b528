# Runs the dwplan command-line tool as a user would. Arguments: DWPLAN, WORK, SOURCE_DIR.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
include(${CMAKE_CURRENT_LIST_DIR}/cli_run.cmake)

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
foreach(sub chain tree plan solve)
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
# The localized tree (the default basis) of the saved chain: every level's span precision within
# 2 eps (eps = 1e-3, the localized default).
run_dwplan(0 out err tree --chain ${WORK}/small --depth 1 --samples-per-room 60
           --out ${WORK}/tree_localized)
expect_files(${WORK}/tree_localized tree.dwt summary.json)
file(READ ${WORK}/tree_localized/summary.json localized_summary)
string(JSON localized_basis GET "${localized_summary}" basis)
string(JSON localized_eps GET "${localized_summary}" precision)
string(JSON localized_levels LENGTH "${localized_summary}" levels)
string(JSON localized_room_level GET "${localized_summary}" room_level)
if(NOT localized_basis STREQUAL "localized" OR NOT localized_eps EQUAL 0.001
   OR localized_levels LESS 3 OR localized_room_level LESS 1)
  message(FATAL_ERROR "tree (localized): basis ${localized_basis}, eps ${localized_eps}, "
                      "${localized_levels} levels, room level ${localized_room_level}")
endif()
math(EXPR last "${localized_levels} - 1")
foreach(j RANGE ${last})
  string(JSON sp GET "${localized_summary}" levels ${j} span_precision)
  string(JSON support GET "${localized_summary}" levels ${j} support_median)
  string(JSON in_span GET "${localized_summary}" levels ${j} rooms in_span)
  if(sp GREATER 2e-3 OR support LESS 1 OR in_span LESS 0)
    message(FATAL_ERROR "tree (localized) level ${j}: span precision ${sp} > 2 eps, support "
                        "${support}, rooms in-span ${in_span}")
  endif()
endforeach()
expect_contains("${out}" "localized basis" "dwplan tree (localized) table")
expect_contains("${out}" "span prec" "dwplan tree (localized) table")
# An orthonormal-only option with the localized basis is refused by name.
run_dwplan(2 out err tree --chain ${WORK}/small --engine spqr --out ${WORK}/bad_tree)
expect_contains("${err}" "--engine applies to --basis orthonormal only" "tree --engine, localized")
if(EXISTS ${WORK}/bad_tree)
  message(FATAL_ERROR "a refused tree run created its output directory")
endif()
# `plan` on the saved localized tree: the Galerkin planner at the room level (the tree's own
# room_level), against the certified reference; its error as a share of the v range is small
# (measured 8.8 % on this 300-state chain; a constant v_hat errs by 36 %) and its log-form Bellman
# certificate finite. Without the reference (--reference none) the same
# plan (the reference was plain, so auto did not balance; --balanced off here) gives the same
# v_hat bits and no reference files; with auto and no reference the plan is balanced.
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree_localized/tree.dwt --out ${WORK}/plan_localized)
set(v_hat_room v_hat_${localized_room_level}.csv)
expect_files(${WORK}/plan_localized v.csv q.csv ${v_hat_room} summary.json)
expect_contains("${out}" "plan (localized tree)" "plan with a localized tree")
file(READ ${WORK}/plan_localized/summary.json galerkin_summary)
string(JSON g_basis GET "${galerkin_summary}" tree_basis)
string(JSON g_level GET "${galerkin_summary}" plan level)
string(JSON g_status GET "${galerkin_summary}" plan status)
string(JSON g_share GET "${galerkin_summary}" plan rms_v_error_share)
string(JSON g_lambda_error GET "${galerkin_summary}" plan lambda_error)
string(JSON g_cert GET "${galerkin_summary}" plan certificate max_abs)
string(JSON g_balanced GET "${galerkin_summary}" plan balanced)
string(JSON g_exact_status GET "${galerkin_summary}" exact status)
if(NOT g_basis STREQUAL "localized" OR NOT g_level EQUAL localized_room_level
   OR NOT g_status STREQUAL "converged" OR NOT g_exact_status STREQUAL "converged"
   OR NOT g_share LESS 0.15 OR g_share LESS 0 OR NOT g_lambda_error LESS 1e-2
   OR NOT g_cert LESS 10 OR NOT g_balanced STREQUAL "OFF")
  message(FATAL_ERROR "plan (localized): basis ${g_basis}, level ${g_level} (room level "
                      "${localized_room_level}), status ${g_status} / exact ${g_exact_status}, "
                      "RMS v error share ${g_share}, lambda error ${g_lambda_error}, certificate "
                      "${g_cert}, balanced ${g_balanced}")
endif()
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree_localized/tree.dwt --reference none --balanced off
           --out ${WORK}/plan_localized_alone)
expect_files(${WORK}/plan_localized_alone q.csv ${v_hat_room} summary.json)
if(EXISTS ${WORK}/plan_localized_alone/v.csv)
  message(FATAL_ERROR "plan --reference none wrote the reference's v.csv")
endif()
file(READ ${WORK}/plan_localized/${v_hat_room} v_hat_with_reference)
file(READ ${WORK}/plan_localized_alone/${v_hat_room} v_hat_alone)
if(NOT v_hat_with_reference STREQUAL v_hat_alone)
  message(FATAL_ERROR "plan --reference none changed the plan's ${v_hat_room}")
endif()
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60 --quiet
           --tree ${WORK}/tree_localized/tree.dwt --reference none
           --out ${WORK}/plan_localized_balanced)
file(READ ${WORK}/plan_localized_balanced/summary.json balanced_alone_summary)
string(JSON g_balanced_alone GET "${balanced_alone_summary}" plan balanced)
string(JSON g_exact_alone TYPE "${balanced_alone_summary}" exact)
if(NOT g_balanced_alone STREQUAL "ON" OR NOT g_exact_alone STREQUAL "NULL")
  message(FATAL_ERROR "plan --reference none: balanced ${g_balanced_alone} (expected ON with "
                      "--balanced auto), exact ${g_exact_alone} (expected null)")
endif()
# `plan --tasks A B` on one loaded tree: DIR/task_1 and DIR/task_2 hold the same v_hat bits as
# planning each task alone (nothing of one task leaks into the next), and DIR/summary.json lists
# both with their directories and the shared tree load.
file(WRITE ${WORK}/task_centre.json "{\"regions\": [{\"type\": \"disk\", \"center\": [1.5, 1.5], \"radius\": 0.3, \"cost\": 0}], \"default_cost\": 1}")
file(WRITE ${WORK}/task_right.json "{\"regions\": [{\"type\": \"disk\", \"center\": [2.55, 1.45], \"radius\": 0.3, \"cost\": 0}], \"default_cost\": 2}")
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree_localized/tree.dwt --reference none --balanced on
           --tasks ${WORK}/task_centre.json ${WORK}/task_right.json --out ${WORK}/plan_tasks)
expect_contains("${out}" "2 tasks on one tree" "plan --tasks")
expect_files(${WORK}/plan_tasks summary.json)
file(READ ${WORK}/plan_tasks/summary.json tasks_summary)
string(JSON tasks_count LENGTH "${tasks_summary}" tasks)
string(JSON tasks_dir_2 GET "${tasks_summary}" tasks 1 dir)
string(JSON tasks_file_2 GET "${tasks_summary}" tasks 1 task)
string(JSON tasks_load GET "${tasks_summary}" tree_load_seconds)
if(NOT tasks_count EQUAL 2 OR NOT tasks_dir_2 STREQUAL "task_2"
   OR NOT tasks_file_2 STREQUAL "${WORK}/task_right.json" OR tasks_load LESS 0)
  message(FATAL_ERROR "plan --tasks summary: ${tasks_count} tasks, second in ${tasks_dir_2} "
                      "from ${tasks_file_2}, tree load ${tasks_load} s")
endif()
set(k 0)
foreach(name task_centre task_right)
  math(EXPR k "${k} + 1")
  expect_files(${WORK}/plan_tasks/task_${k} q.csv ${v_hat_room} summary.json)
  run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60 --quiet
             --tree ${WORK}/tree_localized/tree.dwt --reference none --balanced on
             --task ${WORK}/${name}.json --out ${WORK}/plan_${name})
  file(READ ${WORK}/plan_tasks/task_${k}/${v_hat_room} v_hat_of_tasks)
  file(READ ${WORK}/plan_${name}/${v_hat_room} v_hat_of_one)
  if(NOT v_hat_of_tasks STREQUAL v_hat_of_one)
    message(FATAL_ERROR "plan --tasks: task ${k} (${name}) differs from planning it alone")
  endif()
endforeach()
file(READ ${WORK}/plan_tasks/task_1/${v_hat_room} v_hat_centre)
file(READ ${WORK}/plan_tasks/task_2/${v_hat_room} v_hat_right)
if(v_hat_centre STREQUAL v_hat_right)
  message(FATAL_ERROR "plan --tasks: the two tasks' plans are identical")
endif()
# `fractal --tree` at depth 1 runs the orthonormal tree (depths <= 2): a localized tree file is
# refused by name, and no summary is left.
run_dwplan(2 out err fractal --depth 1 --runs 2 --quiet --tree ${WORK}/tree_localized/tree.dwt
           --out ${WORK}/fractal_localized)
expect_contains("${err}" "holds a localized tree" "fractal --tree with a localized tree")
expect_contains("${err}" "dwplan tree --basis orthonormal" "fractal --tree with a localized tree")
if(EXISTS ${WORK}/fractal_localized/summary.json)
  message(FATAL_ERROR "fractal --tree with a localized tree left summary.json")
endif()
# Orthonormal tree and plan from the saved chain (the fractal world is regenerated for its goal).
run_dwplan(0 out err tree --chain ${WORK}/small --depth 1 --samples-per-room 60 --basis orthonormal
           --out ${WORK}/tree)
file(READ ${WORK}/tree/summary.json tree_summary)
string(JSON tree_levels LENGTH "${tree_summary}" levels)
if(tree_levels LESS 2)
  message(FATAL_ERROR "tree summary has ${tree_levels} levels")
endif()
string(JSON room_in_span GET "${tree_summary}" levels 0 rooms in_span)
string(JSON tree_basis GET "${tree_summary}" basis)
if(NOT tree_basis STREQUAL "orthonormal")
  message(FATAL_ERROR "tree --basis orthonormal: summary basis ${tree_basis}")
endif()
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree/tree.dwt --out ${WORK}/plan)
expect_files(${WORK}/plan z.csv v.csv q.csv v_hat_0.csv summary.json)
file(READ ${WORK}/plan/summary.json plan_summary)
string(JSON exact_status GET "${plan_summary}" exact status)
if(NOT exact_status STREQUAL "converged")
  message(FATAL_ERROR "plan: exact solve status ${exact_status}")
endif()
# The stationary refinement of the level-5 plan: written, and its λ at least as accurate (to
# rounding: a fine level can already be exact).
run_dwplan(0 out err plan --chain ${WORK}/small --depth 1 --samples-per-room 60
           --tree ${WORK}/tree/tree.dwt --level 5 --stationary-share 0.1 --out ${WORK}/plan_refined)
expect_files(${WORK}/plan_refined v_hat_refined.csv summary.json)
file(READ ${WORK}/plan_refined/summary.json refined_summary)
string(JSON refined_states GET "${refined_summary}" stationary_refinement states)
string(JSON refined_lambda_error GET "${refined_summary}" stationary_refinement lambda_error)
string(JSON level5_lambda_error GET "${refined_summary}" levels 0 lambda_error)
if(refined_states LESS 1 OR refined_lambda_error GREATER level5_lambda_error)
  message(FATAL_ERROR "plan --stationary-share: ${refined_states} states, lambda error "
                      "${refined_lambda_error} vs level 5's ${level5_lambda_error}")
endif()
# Level 0 of the planner is the full-resolution problem: its v error must be tiny.
string(JSON rms0 GET "${plan_summary}" levels 0 rms_v_error)
if(rms0 GREATER 1e-6)
  message(FATAL_ERROR "plan: level-0 RMS v error ${rms0} should be ~0")
endif()

# plan also writes log z and the log-form Bellman certificate of the reference and of every written
# level (auto balancing does not trigger on this chain: v range 3.9).
expect_files(${WORK}/plan log_z.csv)
string(JSON plan_balanced GET "${plan_summary}" exact balanced)
string(JSON plan_cert GET "${plan_summary}" exact certificate max_abs)
string(JSON plan_level_cert GET "${plan_summary}" levels 0 certificate max_abs)
if(NOT plan_balanced STREQUAL "OFF" OR plan_cert GREATER 1e-9 OR plan_level_cert GREATER 1e-6)
  message(FATAL_ERROR "plan: balanced ${plan_balanced}, reference certificate ${plan_cert}, "
                      "level-0 certificate ${plan_level_cert}")
endif()

# dwplan solve (the full-resolution baseline, no tree): every solver converges on the small chain
# and writes finite values, the certificate and the BLAS it ran on.
function(expect_finite_column file)
  file(READ ${file} text)
  string(TOLOWER "${text}" text)
  if(text MATCHES "nan|inf")
    message(FATAL_ERROR "${file} holds a NaN or Inf")
  endif()
endfunction()
foreach(solver power arnoldi arpack lanczos shift-invert)
  run_dwplan(0 out err solve --chain ${WORK}/small --depth 1 --samples-per-room 60
             --solver ${solver} --out ${WORK}/solve_${solver})
  expect_files(${WORK}/solve_${solver} v.csv log_z.csv z.csv summary.json)
  expect_finite_column(${WORK}/solve_${solver}/v.csv)
  expect_finite_column(${WORK}/solve_${solver}/log_z.csv)
  file(READ ${WORK}/solve_${solver}/summary.json solve_summary)
  string(JSON solve_status GET "${solve_summary}" status)
  string(JSON solve_residual GET "${solve_summary}" residual)
  string(JSON solve_balanced GET "${solve_summary}" balanced)
  string(JSON solve_range GET "${solve_summary}" v_range)
  string(JSON solve_cert GET "${solve_summary}" certificate max_abs)
  string(JSON solve_matvecs GET "${solve_summary}" matvecs)
  string(JSON solve_blas GET "${solve_summary}" blas name)
  if(NOT solve_status STREQUAL "converged" OR solve_residual GREATER 1e-10
     OR NOT solve_balanced STREQUAL "OFF" OR solve_range LESS 1 OR solve_range GREATER 10
     OR solve_cert GREATER 1e-6 OR solve_matvecs LESS 1 OR solve_blas STREQUAL "")
    message(FATAL_ERROR "solve --solver ${solver}: status ${solve_status}, residual "
                        "${solve_residual}, balanced ${solve_balanced}, v range ${solve_range}, "
                        "certificate ${solve_cert}, ${solve_matvecs} mat-vecs, BLAS '${solve_blas}'")
  endif()
  if(EXISTS ${WORK}/solve_${solver}/tree.dwt)
    message(FATAL_ERROR "solve wrote a tree")
  endif()
endforeach()
# A task whose v spans more than double resolves (cost 400 outside the goal disk: plain v range
# 48.7 with certificate 2.3, balanced 74.5 certified to 6e-11, measured): --balanced on
# certifies it, off does not, and auto balances it too.
file(WRITE ${WORK}/steep_task.json "{\"regions\": [{\"type\": \"disk\", \"center\": [2.55, 1.45], \"radius\": 0.3, \"cost\": 0}], \"default_cost\": 400}")
foreach(mode on off auto)
  run_dwplan(0 out err solve --chain ${WORK}/small --depth 1 --samples-per-room 60
             --task ${WORK}/steep_task.json --balanced ${mode} --out ${WORK}/solve_steep_${mode})
  expect_files(${WORK}/solve_steep_${mode} v.csv log_z.csv z.csv summary.json)
  expect_finite_column(${WORK}/solve_steep_${mode}/v.csv)
  file(READ ${WORK}/solve_steep_${mode}/summary.json steep_summary)
  string(JSON steep_balanced_${mode} GET "${steep_summary}" balanced)
  string(JSON steep_rounds_${mode} GET "${steep_summary}" rounds)
  string(JSON steep_status_${mode} GET "${steep_summary}" status)
  string(JSON steep_cert_${mode} GET "${steep_summary}" certificate max_abs)
  string(JSON steep_range_${mode} GET "${steep_summary}" v_range)
endforeach()
if(NOT steep_balanced_on STREQUAL "ON" OR NOT steep_status_on STREQUAL "converged"
   OR steep_rounds_on LESS 2 OR steep_cert_on GREATER 1e-10 OR steep_range_on LESS 60
   OR NOT steep_balanced_off STREQUAL "OFF" OR steep_cert_off LESS 1e-3
   OR steep_range_off GREATER 60 OR NOT steep_balanced_auto STREQUAL "ON"
   OR steep_cert_auto GREATER 1e-10)
  message(FATAL_ERROR "solve --balanced on/off/auto on a steep task: balanced ${steep_balanced_on}/"
                      "${steep_balanced_off}/${steep_balanced_auto}, certificate ${steep_cert_on}/"
                      "${steep_cert_off}/${steep_cert_auto}, v range ${steep_range_on}/"
                      "${steep_range_off}/${steep_range_auto}, status ${steep_status_on}")
endif()
# --solver goal-ball (planning/goal_ball_solve.hpp) on the same steep task: certified without an
# eigensolver over the chain, the balanced solve's v range, no z.csv (v spans beyond its range).
run_dwplan(0 out err solve --chain ${WORK}/small --depth 1 --samples-per-room 60
           --task ${WORK}/steep_task.json --solver goal-ball --out ${WORK}/solve_goal_ball)
expect_files(${WORK}/solve_goal_ball v.csv log_z.csv summary.json)
expect_finite_column(${WORK}/solve_goal_ball/v.csv)
file(READ ${WORK}/solve_goal_ball/summary.json ball_summary)
string(JSON ball_certified GET "${ball_summary}" certified)
string(JSON ball_cert GET "${ball_summary}" certificate max_abs)
string(JSON ball_range GET "${ball_summary}" v_range)
string(JSON ball_unresolved GET "${ball_summary}" unresolved)
if(NOT ball_certified STREQUAL "ON" OR ball_cert GREATER 1e-10 OR NOT ball_unresolved EQUAL 0
   OR ball_range LESS 60 OR ball_range GREATER 90)
  message(FATAL_ERROR "solve --solver goal-ball on the steep task: certified ${ball_certified}, "
                      "certificate ${ball_cert}, v range ${ball_range} (balanced solve "
                      "${steep_range_on}), ${ball_unresolved} unresolved")
endif()
# Bad --solver / --balanced values are refused by name with status 2, before any output.
run_dwplan(2 out err solve --chain ${WORK}/small --solver eigs --out ${WORK}/solve_bad1)
expect_contains("${err}" "--solver eigs" "solve --solver eigs")
run_dwplan(2 out err solve --chain ${WORK}/small --balanced maybe --out ${WORK}/solve_bad2)
expect_contains("${err}" "--balanced maybe" "solve --balanced maybe")
run_dwplan(2 out err plan --chain ${WORK}/small --tree ${WORK}/tree/tree.dwt --balanced yes
           --out ${WORK}/plan_bad_balanced)
expect_contains("${err}" "--balanced yes" "plan --balanced yes")
foreach(bad solve_bad1 solve_bad2 plan_bad_balanced)
  if(EXISTS ${WORK}/${bad}/summary.json)
    message(FATAL_ERROR "a refused run (${bad}) left summary.json")
  endif()
endforeach()
message(STATUS "solve cli tests passed")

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
# The fractal example end to end at depth 1 (fast): summary.json, values.csv and PNG figures
# that are PNG files; --quiet prints nothing.
run_dwplan(0 out err fractal --help)
expect_contains("${out}" "--config" "dwplan fractal --help")
expect_contains("${out}" "--k-lp" "dwplan fractal --help")
run_dwplan(0 out err fractal --depth 1 --runs 10 --quiet --out ${WORK}/fractal)
if(NOT out STREQUAL "")
  message(FATAL_ERROR "dwplan fractal --quiet printed:\n${out}")
endif()
set(fractal_pngs world.png cost.png values.png scaling_functions.png levels.png
                 local_planning.png trajectories.png)
expect_files(${WORK}/fractal summary.json values.csv ${fractal_pngs})
foreach(png ${fractal_pngs})
  file(READ ${WORK}/fractal/${png} magic LIMIT 8 HEX)
  if(NOT magic STREQUAL "89504e470d0a1a0a")
    message(FATAL_ERROR "${WORK}/fractal/${png} is not a PNG file (starts with ${magic})")
  endif()
endforeach()
file(READ ${WORK}/fractal/summary.json fractal_summary)
string(JSON fractal_level GET "${fractal_summary}" global_plan level)
string(JSON fractal_h GET "${fractal_summary}" parameters h)
string(JSON fractal_states GET "${fractal_summary}" world states)
string(JSON fractal_exact GET "${fractal_summary}" exact status)
if(NOT fractal_level EQUAL 8 OR NOT fractal_states EQUAL 500 OR NOT fractal_exact STREQUAL "converged")
  message(FATAL_ERROR "fractal summary: level ${fractal_level}, states ${fractal_states}, "
                      "exact ${fractal_exact} (expected 8, 500, converged)")
endif()
# Level 0 is the full-resolution problem solved to residual 1e-8 (power iteration): v error
# ~1e-5 (8.5e-6 measured), far below the ~0.2 of the coarse levels.
string(JSON fractal_rms0 GET "${fractal_summary}" levels 0 rms_v_error)
if(fractal_rms0 GREATER 1e-4)
  message(FATAL_ERROR "fractal: level-0 RMS v error ${fractal_rms0} should be < 1e-4")
endif()
# Phases (iv)-(v): local planning added wavelets; the closed loop ran 10 runs per policy and
# reports a success rate for each.
string(JSON fractal_added GET "${fractal_summary}" local_planning augmented_wavelets
            wavelets_added)
if(fractal_added LESS 1)
  message(FATAL_ERROR "fractal: local planning added ${fractal_added} wavelets")
endif()
foreach(policy "full resolution" "global level 8" "global + local")
  string(JSON runs GET "${fractal_summary}" closed_loop "${policy}" runs)
  string(JSON rate GET "${fractal_summary}" closed_loop "${policy}" success_rate)
  if(NOT runs EQUAL 10 OR rate LESS 0 OR rate GREATER 1)
    message(FATAL_ERROR "fractal closed loop '${policy}': runs ${runs}, success_rate ${rate}")
  endif()
  # The strict experiment (a wall contact ends the run, noise x strict_noise_scale): every run
  # ends as a success, a collision, a timeout or a planning failure.
  string(JSON sruns GET "${fractal_summary}" closed_loop collision_ends_the_run "${policy}" runs)
  string(JSON sok GET "${fractal_summary}" closed_loop collision_ends_the_run "${policy}" successes)
  string(JSON shit GET "${fractal_summary}" closed_loop collision_ends_the_run "${policy}"
              collisions)
  string(JSON sout GET "${fractal_summary}" closed_loop collision_ends_the_run "${policy}" timeouts)
  string(JSON sfail GET "${fractal_summary}" closed_loop collision_ends_the_run "${policy}"
              planning_failures)
  math(EXPR send "${sok} + ${shit} + ${sout} + ${sfail}")
  if(NOT sruns EQUAL 10 OR NOT send EQUAL 10)
    message(FATAL_ERROR "fractal strict closed loop '${policy}': ${sruns} runs, ${sok} successes, "
                        "${shit} collisions, ${sout} timeouts, ${sfail} planning failures")
  endif()
endforeach()
string(JSON strict_rule GET "${fractal_summary}" closed_loop collision_ends_the_run collision_policy)
expect_contains("${strict_rule}" "fail" "fractal strict closed loop rule")
# Bad parameters are refused by name before any work: exit 2, no summary.json.
file(WRITE ${WORK}/fractal_config.json "{\"h\": 0.01, \"sigmaa\": 2}")
run_dwplan(2 out err fractal --config ${WORK}/fractal_config.json --out ${WORK}/fractal_bad1)
expect_contains("${err}" "sigmaa" "fractal config with an unknown key")
run_dwplan(2 out err fractal --depth 1 --h 2 --out ${WORK}/fractal_bad2)
expect_contains("${err}" "h = 2" "fractal --h out of range")
expect_contains("${err}" "(0, 1]" "fractal --h out of range")
run_dwplan(2 out err fractal --depth 1 --collision bounce --out ${WORK}/fractal_bad3)
expect_contains("${err}" "bounce" "fractal --collision not a wall rule")
if(EXISTS ${WORK}/fractal_bad1/summary.json OR EXISTS ${WORK}/fractal_bad2/summary.json
   OR EXISTS ${WORK}/fractal_bad3/summary.json)
  message(FATAL_ERROR "a refused fractal run left summary.json")
endif()

# --- `dwplan fractal` at scale (issues 14 and 15): the localized tree and the balanced reference,
# at depth 1 so that it runs in seconds. basis localized: the Galerkin planner (balanced, since
# the reference is) plans at the room level and drives the "global level l" policy; local
# planning is the balanced Bellman region on v̂ (Algorithm 3 takes the orthonormal tree) and drives
# "global + local"; balanced on: the certified v drives "full resolution", the plain solve's z its
# own policy.
run_dwplan(0 out err fractal --depth 1 --runs 4 --strict-noise-scale 0 --quiet --basis localized
           --balanced on --save-tree ${WORK}/fractal_scale.dwt --out ${WORK}/fractal_scale)
expect_files(${WORK}/fractal_scale summary.json values.csv world.png values.png trajectories.png
             local_planning.png)
if(EXISTS ${WORK}/fractal_scale/levels.png)
  message(FATAL_ERROR "fractal --basis localized drew the orthonormal sweep's level figure")
endif()
file(READ ${WORK}/fractal_scale/summary.json scale_summary)
string(JSON scale_basis GET "${scale_summary}" tree basis)
string(JSON scale_certified GET "${scale_summary}" exact certified)
string(JSON scale_room_level GET "${scale_summary}" tree room_level)
string(JSON scale_level GET "${scale_summary}" global_plan level)
string(JSON scale_balanced GET "${scale_summary}" global_plan balanced)
string(JSON scale_lambda_error GET "${scale_summary}" global_plan lambda_relative_error)
string(JSON scale_rms GET "${scale_summary}" global_plan rms_v_error_share_of_range)
string(JSON scale_route_rms GET "${scale_summary}" global_plan route_rms_v_error)
string(JSON scale_build GET "${scale_summary}" global_plan operators_build_seconds)
string(JSON scale_solve GET "${scale_summary}" global_plan times solve_seconds)
string(JSON scale_local GET "${scale_summary}" local_planning method)
string(JSON scale_local_states GET "${scale_summary}" local_planning region_states)
string(JSON scale_lambda_source GET "${scale_summary}" global_plan lambda_source)
if(NOT scale_basis STREQUAL "localized" OR NOT scale_certified STREQUAL "balanced")
  message(FATAL_ERROR "fractal --basis localized --balanced on: tree basis ${scale_basis}, "
                      "certified ${scale_certified} (expected localized, balanced)")
endif()
# Finite and plausible: λ̂ within 1 % of λ, the RMS v error below half the v range (the room level
# has one function per room: it is rough, not wrong), every time recorded.
if(NOT scale_level EQUAL scale_room_level OR NOT scale_balanced STREQUAL "ON"
   OR NOT scale_lambda_error LESS 0.01 OR NOT scale_rms LESS 0.5 OR NOT scale_route_rms GREATER_EQUAL 0
   OR NOT scale_build GREATER_EQUAL 0 OR NOT scale_solve GREATER_EQUAL 0)
  message(FATAL_ERROR "fractal --basis localized global_plan: level ${scale_level} (room level "
                      "${scale_room_level}), balanced ${scale_balanced}, lambda error "
                      "${scale_lambda_error}, RMS share ${scale_rms}, route RMS ${scale_route_rms}, "
                      "build ${scale_build} s, solve ${scale_solve} s")
endif()
expect_contains("${scale_local}" "bellman_region_on_value" "fractal --basis localized: local")
expect_contains("${scale_lambda_source}" "goal_eigenvalue" "fractal --basis localized: λ")
if(NOT scale_local_states GREATER 0)
  message(FATAL_ERROR "fractal --basis localized: local region of ${scale_local_states} states")
endif()
# Both certificates are reported; the balanced one certifies (max |r| ≤ 1e-10 is its stopping
# rule), and both give the value at the start.
string(JSON cert_balanced GET "${scale_summary}" exact balanced certificate max_abs_residual)
string(JSON cert_plain GET "${scale_summary}" exact plain certificate max_abs_residual)
string(JSON start_balanced GET "${scale_summary}" exact balanced certificate v_at_start)
string(JSON start_plain GET "${scale_summary}" exact plain certificate v_at_start)
if(cert_balanced GREATER 1e-10 OR cert_plain LESS 0 OR start_balanced LESS_EQUAL 0
   OR start_plain LESS_EQUAL 0)
  message(FATAL_ERROR "fractal certificates: balanced max |r| ${cert_balanced}, plain "
                      "${cert_plain}, v at the start ${start_balanced} / ${start_plain}")
endif()
foreach(policy "full resolution" "full resolution (plain solve)" "global level ${scale_level}"
               "global + local")
  string(JSON runs GET "${scale_summary}" closed_loop "${policy}" runs)
  string(JSON cost GET "${scale_summary}" closed_loop "${policy}" mean_cost)
  if(NOT runs EQUAL 4 OR NOT cost GREATER_EQUAL 0)
    message(FATAL_ERROR "fractal --basis localized closed loop '${policy}': runs ${runs}, "
                        "mean cost ${cost}")
  endif()
endforeach()
# values.csv holds the certified v, log z and the global plan's v̂, never 0/Inf/NaN.
file(STRINGS ${WORK}/fractal_scale/values.csv scale_values)
list(GET scale_values 0 scale_header)
if(NOT scale_header STREQUAL "x,y,room,group,q,v,log_z,v_hat_${scale_level}")
  message(FATAL_ERROR "fractal --basis localized values.csv header: ${scale_header}")
endif()
foreach(bad "nan" "inf")
  string(FIND "${scale_values}" "${bad}" at)
  if(NOT at EQUAL -1)
    message(FATAL_ERROR "fractal values.csv holds '${bad}'")
  endif()
endforeach()
# The saved localized tree loads back; with the orthonormal basis it is refused by name.
# An explicit --level replaces the room level on the localized tree.
run_dwplan(0 out err fractal --depth 1 --runs 2 --strict-noise-scale 0 --quiet --basis localized
           --level 2 --tree ${WORK}/fractal_scale.dwt --out ${WORK}/fractal_scale_loaded)
file(READ ${WORK}/fractal_scale_loaded/summary.json scale_loaded)
string(JSON scale_from GET "${scale_loaded}" tree loaded_from)
expect_contains("${scale_from}" "fractal_scale.dwt" "fractal --tree with a localized tree")
string(JSON scale_given GET "${scale_loaded}" global_plan level)
string(JSON scale_given_rule GET "${scale_loaded}" global_plan level_rule)
if(NOT scale_given EQUAL 2)
  message(FATAL_ERROR "fractal --basis localized --level 2 planned at level ${scale_given}")
endif()
expect_contains("${scale_given_rule}" "given" "fractal --basis localized --level 2")
run_dwplan(2 out err fractal --depth 1 --runs 2 --quiet --basis orthonormal
           --tree ${WORK}/fractal_scale.dwt --out ${WORK}/fractal_scale_bad1)
expect_contains("${err}" "holds a localized tree" "fractal --basis orthonormal, localized file")
run_dwplan(2 out err fractal --depth 1 --basis wavelets --out ${WORK}/fractal_scale_bad2)
expect_contains("${err}" "basis = 'wavelets'" "fractal --basis not a basis")
run_dwplan(2 out err fractal --depth 5 --out ${WORK}/fractal_scale_bad3)
expect_contains("${err}" "[1, 4]" "fractal --depth 5")
run_dwplan(2 out err fractal --depth 1 --balanced maybe --out ${WORK}/fractal_scale_bad4)
expect_contains("${err}" "balanced = 'maybe'" "fractal --balanced not a mode")
message(STATUS "cli tests passed")
# dwplan fractal --save-tree / --tree: the second run loads the first run's tree and plans the
# same (bit-identical λ̂ of the global plan); a tree of another ε or chain is refused by name.
run_dwplan(0 out err fractal --depth 1 --runs 2 --quiet --save-tree ${WORK}/fractal_tree.dwt
           --out ${WORK}/fractal_saved)
run_dwplan(0 out err fractal --depth 1 --runs 2 --quiet --tree ${WORK}/fractal_tree.dwt
           --out ${WORK}/fractal_loaded)
file(READ ${WORK}/fractal_saved/summary.json saved_summary)
file(READ ${WORK}/fractal_loaded/summary.json loaded_summary)
string(JSON saved_lambda GET "${saved_summary}" global_plan lambda)
string(JSON loaded_lambda GET "${loaded_summary}" global_plan lambda)
string(JSON loaded_from GET "${loaded_summary}" tree loaded_from)
if(NOT saved_lambda STREQUAL loaded_lambda OR NOT loaded_from STREQUAL "${WORK}/fractal_tree.dwt")
  message(FATAL_ERROR "fractal --tree: lambda ${loaded_lambda} vs ${saved_lambda} when built, "
                      "loaded_from '${loaded_from}'")
endif()
run_dwplan(2 out err fractal --depth 1 --runs 2 --eps 1e-5 --tree ${WORK}/fractal_tree.dwt
           --out ${WORK}/fractal_bad3)
expect_contains("${err}" "--tree" "fractal --tree with another eps")
expect_contains("${err}" "eps" "fractal --tree with another eps")
run_dwplan(2 out err fractal --depth 1 --runs 2 --seed 2 --tree ${WORK}/fractal_tree.dwt
           --out ${WORK}/fractal_bad4)
expect_contains("${err}" "fingerprint" "fractal --tree of another chain")
message(STATUS "fractal --tree tests passed")
# dwplan quadrotor (issue 6): a short run writes summary.json with a success rate per task and
# level and the Fig. 7 PNGs, and (default policy) the level-4 refinement's re-solved states and
# its converged matrix-free completion; a bad option is refused by name.
run_dwplan(0 out err quadrotor --runs 3 --tasks 1 --time-limit 20
           --quiet --threads 2
           --out ${WORK}/quadrotor)
expect_files(${WORK}/quadrotor summary.json task1_level0.png task1_level4.png)
file(READ ${WORK}/quadrotor/summary.json quadrotor_summary)
foreach(level level_0 level_4)
  string(JSON rate GET "${quadrotor_summary}" tasks task1 levels ${level} success_rate)
  string(JSON runs GET "${quadrotor_summary}" tasks task1 levels ${level} runs)
  if(NOT runs EQUAL 3 OR rate LESS 0 OR rate GREATER 1)
    message(FATAL_ERROR "quadrotor ${level}: runs ${runs}, success_rate ${rate}")
  endif()
endforeach()
string(JSON refine_below GET "${quadrotor_summary}" parameters refine_below)
string(JSON refined GET "${quadrotor_summary}" tasks task1 levels level_4 refined_states)
string(JSON completion GET "${quadrotor_summary}" tasks task1 levels level_4 completion_status)
if(NOT refine_below EQUAL 0.1 OR refined LESS 1000 OR refined GREATER 40000
   OR NOT completion STREQUAL "converged")
  message(FATAL_ERROR "quadrotor refinement: refine_below ${refine_below}, refined_states "
                      "${refined}, completion_status ${completion}")
endif()
run_dwplan(2 out err quadrotor --runs 3 --k-rhc 0 --out ${WORK}/quadrotor_bad)
expect_contains("${err}" "k_rhc" "quadrotor --k-rhc 0")
if(EXISTS ${WORK}/quadrotor_bad/summary.json)
  message(FATAL_ERROR "a refused quadrotor run left summary.json")
endif()
run_dwplan(2 out err quadrotor --runs 3 --refine-below 1 --out ${WORK}/quadrotor_bad)
expect_contains("${err}" "--refine-below = 1" "quadrotor --refine-below 1")
message(STATUS "quadrotor cli tests passed")
