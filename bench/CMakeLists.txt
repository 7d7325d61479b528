find_package(benchmark REQUIRED CONFIG)

# dwplan_add_benchmark(NAME SOURCES ... LIBS ...)
function(dwplan_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark dwplan_build_flags)
endfunction()

dwplan_add_benchmark(chain_benchmark SOURCES chain_benchmark.cpp LIBS dwplan_chain)

# World queries (segment_free, is_free, clearance) and fractal generation, depths 2/4/6.
dwplan_add_benchmark(world_benchmark SOURCES world_benchmark.cpp LIBS dwplan_world)

# Full-resolution Perron solvers vs the multiscale planner on the fractal family (issue 4), and
# the per-level fractal table (fractal_plan_table DEPTH ...).
dwplan_add_benchmark(planning_benchmark SOURCES planning_benchmark.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world)
dwplan_add_benchmark(fractal_plan_table SOURCES fractal_plan_table.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world)
# Plain vs balanced full-resolution solves, depths 3-4 (issue 14).
dwplan_add_benchmark(balanced_solve_benchmark SOURCES balanced_solve_benchmark.cpp
  LIBS dwplan_planning dwplan_chain dwplan_world)

# Multiscale planning (the Galerkin planner on the localized tree, rooms and 4 bases per room) vs
# every full-resolution solver, 10 tasks per fractal world, depths from DWPLAN_BENCH_DEPTHS
# (issue 15, "Speed against full resolution"; per-task table in $DWPLAN_BENCH_TABLE).
dwplan_add_benchmark(scale_benchmark SOURCES scale_benchmark.cpp
  LIBS dwplan_planning dwplan_tree dwplan_chain dwplan_world nlohmann_json::nlohmann_json)

dwplan_add_benchmark(tree_benchmark SOURCES tree_benchmark.cpp LIBS dwplan_tree)
dwplan_add_benchmark(localized_tree_benchmark SOURCES localized_tree_benchmark.cpp
  LIBS dwplan_tree dwplan_world)

# Kronecker mat-vecs (40,000 / 10^6 states), the 40,000-state quadrotor task at levels 0/2/4 vs
# full resolution, and the 8·10^6-state three-factor solve (issue 6).
dwplan_add_benchmark(kronecker_benchmark SOURCES kronecker_benchmark.cpp LIBS dwplan_quadrotor)

# The fractal closed loop (issue 5): 100 seeded receding-horizon runs with the full-resolution z,
# depths 1 and 2, wall contact = failure / stay; the three policies of `dwplan fractal` (full,
# global level 8, global + local) side by side; and the cost of one replan.
dwplan_add_benchmark(closed_loop_benchmark SOURCES closed_loop_benchmark.cpp
  LIBS dwplan_control dwplan_local dwplan_planning dwplan_tree)

# Local planning (Algorithm 3) on the fractal task at level 8: errors before/after, occupancy
# L1 difference, wavelets added (tree cached in $DWPLAN_LOCAL_TREE, default /tmp/local_tree.dwt).
dwplan_add_benchmark(local_planning_benchmark SOURCES local_planning_benchmark.cpp
  LIBS dwplan_local dwplan_planning dwplan_tree dwplan_chain dwplan_world)

# Algorithm 3 on the localized tree (LocalizedLocalPlanner) vs the room-level global plan it
# refines, depths from DWPLAN_BENCH_DEPTHS (default "3,4"; issue 15).
dwplan_add_benchmark(localized_local_benchmark SOURCES localized_local_benchmark.cpp
  LIBS dwplan_local dwplan_planning dwplan_tree dwplan_chain dwplan_world)
