find_package(benchmark REQUIRED CONFIG)

# dwplan_add_benchmark(NAME SOURCES ... LIBS ...)
function(dwplan_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark dwplan_build_flags)
endfunction()

dwplan_add_benchmark(chain_benchmark SOURCES chain_benchmark.cpp LIBS dwplan_chain)
