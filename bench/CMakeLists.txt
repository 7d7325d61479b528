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

dwplan_add_benchmark(tree_benchmark SOURCES tree_benchmark.cpp LIBS dwplan_tree)
