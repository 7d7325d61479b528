find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

# dwplan_add_test(NAME SOURCES ... LIBS ...): one GoogleTest executable per component.
function(dwplan_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main dwplan_build_flags)
  target_compile_definitions(${name} PRIVATE
    DWPLAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" DWPLAN_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 1200)
endfunction()

dwplan_add_test(world_tests
  SOURCES world_test.cpp state_set_test.cpp fractal_world_test.cpp
  LIBS dwplan_world)

dwplan_add_test(chain_tests
  SOURCES dynamics_test.cpp kernel_density_test.cpp markov_chain_test.cpp
  LIBS dwplan_chain)

dwplan_add_test(io_tests
  SOURCES io_test.cpp
  LIBS dwplan_io)

dwplan_add_test(planning_tests
  SOURCES perron_solvers_test.cpp planning_metrics_test.cpp multiscale_planner_test.cpp
          desirability_policy_test.cpp balanced_solve_test.cpp mmatrix_solver_test.cpp
  LIBS dwplan_planning)

dwplan_add_test(tree_tests
  SOURCES tree_test.cpp
  LIBS dwplan_tree)

# The tree file with the localized tree (version 3, issue 13).
dwplan_add_test(tree_file_tests
  SOURCES tree_file_test.cpp
  LIBS dwplan_tree dwplan_chain dwplan_world)

# Accuracy regression checks against datasets/regression/*.json (issue 4).
dwplan_add_test(regression_tests
  SOURCES regression_test.cpp quadrotor_regression_test.cpp
  LIBS dwplan_quadrotor dwplan_planning dwplan_tree dwplan_chain dwplan_world dwplan_io)
if(DWPLAN_SANITIZE)
  target_compile_definitions(regression_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

# Localization of the scaling functions at the room and group levels (issue 3, paper Fig. 2).
dwplan_add_test(localization_tests
  SOURCES localization_test.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world)
if(DWPLAN_SANITIZE)
  target_compile_definitions(localization_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

# The localized (interpolative) diffusion wavelet tree (issue 13).
dwplan_add_test(localized_tree_tests
  SOURCES localized_tree_test.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world)
if(DWPLAN_SANITIZE)
  target_compile_definitions(localized_tree_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

# The speed benchmark's task rule and route metric (bench/scale_tasks.hpp, issue 15).
dwplan_add_test(scale_tasks_tests SOURCES scale_tasks_test.cpp LIBS dwplan_planning dwplan_world)

# The Galerkin pencil planner on the localized tree (issue 15).
dwplan_add_test(galerkin_planner_tests
  SOURCES galerkin_planner_test.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world)
if(DWPLAN_SANITIZE)
  target_compile_definitions(galerkin_planner_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

dwplan_add_test(local_tests
  SOURCES local_planner_test.cpp
  LIBS dwplan_local)
if(DWPLAN_SANITIZE)
  target_compile_definitions(local_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

# Algorithm 3 on the localized tree with the Galerkin pencil (issue 15).
dwplan_add_test(localized_local_tests
  SOURCES localized_local_planner_test.cpp
  LIBS dwplan_local dwplan_world dwplan_chain)
if(DWPLAN_SANITIZE)
  target_compile_definitions(localized_local_tests PRIVATE DWPLAN_SANITIZED_BUILD)
endif()

# λ from the Dirichlet problems around the goal (the planners' completion and local regions).
dwplan_add_test(goal_eigenvalue_tests
  SOURCES goal_eigenvalue_test.cpp goal_ball_solve_test.cpp
  LIBS dwplan_planning)

# The local Bellman region on a global value, balanced (global + local on the localized tree).
dwplan_add_test(bellman_region_refiner_tests
  SOURCES bellman_region_refiner_test.cpp
  LIBS dwplan_local)

# Figures (Cairo), the fractal command's configuration and progress (apps/, synthetic data).
dwplan_add_test(figures_tests
  SOURCES figures_test.cpp
  LIBS dwplan_apps_figures)

# Kronecker operators, contractions and planner; the quadrotor (issue 6).
dwplan_add_test(kronecker_tests
  SOURCES kronecker_test.cpp quadrotor_test.cpp
  LIBS dwplan_quadrotor)

# Passive transition from a continuous state, receding-horizon control, the closed loop (issue 5).
dwplan_add_test(control_tests
  SOURCES control_test.cpp closed_loop_test.cpp run_statistics_test.cpp
  LIBS dwplan_control dwplan_planning)

# The matrix-free Bellman completion on a Kronecker chain vs UMFPACK on the product (issue 6).
dwplan_add_test(kronecker_completion_tests
  SOURCES kronecker_completion_test.cpp
  LIBS dwplan_quadrotor)

# The multiscale planner on a three-factor Kronecker chain (issue 6, the 3-D reduced model).
dwplan_add_test(kronecker_planner_tests
  SOURCES kronecker_planner_test.cpp
  LIBS dwplan_quadrotor)

# The Galerkin pencil on a Kronecker chain with localized axis trees (issue 15).
dwplan_add_test(kronecker_galerkin_tests
  SOURCES kronecker_galerkin_test.cpp
  LIBS dwplan_quadrotor)

# The quadrotor's outer loop on the Kronecker chain and its 12-D closed loop (issue 6).
dwplan_add_test(quadrotor_loop_tests
  SOURCES quadrotor_closed_loop_test.cpp
  LIBS dwplan_quadrotor)

# The house's dependency rule: includes run one way along the pipeline (scripts/check_layering.sh).
add_test(NAME layering_check COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_layering.sh)

# The command-line tool, run as a user would (exit codes, messages, output files).
add_test(NAME cli_tests
         COMMAND ${CMAKE_COMMAND} -DDWPLAN=$<TARGET_FILE:dwplan_cli>
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/cli_work
                 -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)

# The bad-input table (issue 16): every case of bad_inputs/cases.tsv exits with status 2, names
# the file/field/value at fault and leaves the output directory as it was; docs/bad_inputs.md is
# generated from the same list (scripts/bad_input_table.sh) and must be up to date.
add_test(NAME cli_bad_inputs
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs/run_cases.sh $<TARGET_FILE:dwplan_cli>
                 ${CMAKE_CURRENT_BINARY_DIR}/bad_inputs_work)
add_test(NAME bad_inputs_doc COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/bad_input_table.sh --check)

# Resource guards and fault injection (issue 16): atomic outputs, the memory guard, SIGINT/SIGTERM
# and injected output faults on the real tool, numerical failures as statuses.
dwplan_add_test(atomic_output_tests SOURCES atomic_output_test.cpp LIBS dwplan_io)
dwplan_add_test(numerics_status_tests
  SOURCES numerics_status_test.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain)
if(DWPLAN_SANITIZE)
  set(DWPLAN_INTERRUPT_LIMIT 3)  # seconds from the signal to the exit (Release: 1)
else()
  set(DWPLAN_INTERRUPT_LIMIT 1)
endif()
add_test(NAME cli_memory_guard
         COMMAND ${CMAKE_COMMAND} -DDWPLAN=$<TARGET_FILE:dwplan_cli>
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/memory_guard_work
                 -DSANITIZED=${DWPLAN_SANITIZE}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/memory_guard_test.cmake)
add_test(NAME cli_interrupt
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/interrupt_test.sh $<TARGET_FILE:dwplan_cli>
                 ${CMAKE_CURRENT_BINARY_DIR}/interrupt_work ${DWPLAN_INTERRUPT_LIMIT})
add_test(NAME cli_fault_injection
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault_injection_test.sh $<TARGET_FILE:dwplan_cli>
                 ${CMAKE_CURRENT_BINARY_DIR}/fault_injection_work 16)
set_tests_properties(cli_memory_guard cli_interrupt cli_fault_injection PROPERTIES TIMEOUT 600)

# The user's examples (examples/, a standalone find_package project) built in the main build
# too, so a broken example fails the normal build, and run on their small default sizes.
foreach(example fractal_pipeline kronecker_model)
  add_executable(example_${example} ${PROJECT_SOURCE_DIR}/examples/${example}.cpp)
  target_link_libraries(example_${example} PRIVATE dwplan dwplan_build_flags)
endforeach()
add_test(NAME example_fractal_pipeline
         COMMAND example_fractal_pipeline ${PROJECT_SOURCE_DIR}/datasets/worlds/two_rooms.json)
add_test(NAME example_kronecker_model COMMAND example_kronecker_model)

# docs/pipeline.svg is rendered from docs/pipeline.dot (scripts/render_design.sh): re-render
# into the build tree and fail when the committed picture is stale.
find_program(DWPLAN_DOT dot)
if(DWPLAN_DOT)
  add_test(NAME design_picture_current
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/render_design.sh
                   --check ${CMAKE_CURRENT_BINARY_DIR}/design_work)
endif()

# find_package(dwplan) from an installed tree builds and runs a tiny consumer and the examples.
if(NOT DWPLAN_SANITIZE)
  add_test(NAME consumer_find_package
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                   -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   -DEXAMPLES_DIR=${PROJECT_SOURCE_DIR}/examples
                   -DWORLD=${PROJECT_SOURCE_DIR}/datasets/worlds/two_rooms.json
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
  set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 600)
endif()

# Fuzz targets of the input parsers and their replay tests fuzz_replay_* (docs/fuzzing.md).
add_subdirectory(fuzz)
