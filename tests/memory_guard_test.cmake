# The memory guard (issue 16; apps/memory_estimate.hpp). Arguments: DWPLAN, WORK, SANITIZED.
#  - Every subcommand with --max-memory 1MiB refuses before building anything: exit 2, a message
#    naming the estimate, the limit and what to change, and its output directory never created.
#  - Bad --max-memory values exit 2 naming the option and the value.
#  - The model against a measured peak: a depth-2 `dwplan tree` (2,500 states, localized) and a
#    depth-2 `dwplan solve` record their estimate and their peak RSS (getrusage) in summary.json;
#    the two agree within a factor of 2 (Release; ASan's shadow memory inflates the RSS, so a
#    sanitized build checks only that the figures are there).
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

include(${CMAKE_CURRENT_LIST_DIR}/cli_run.cmake)

# Refused before anything is built or written.
set(small --world fractal --depth 1 --samples-per-room 60)
foreach(case chain tree solve plan fractal quadrotor)
  set(args ${case})
  if(case STREQUAL "fractal")
    list(APPEND args --depth 1 --samples-per-room 60)
  elseif(NOT case STREQUAL "quadrotor")
    list(APPEND args ${small})
  endif()
  set(dir ${WORK}/refused_${case})
  run_dwplan(2 out err ${args} --max-memory 1MiB --out ${dir} --quiet)
  expect_contains("${err}" "needs an estimated" "${case} --max-memory 1MiB")
  expect_contains("${err}" "limit 1.00 MiB (--max-memory 1MiB)" "${case} --max-memory 1MiB")
  expect_contains("${err}" "To need less:" "${case} --max-memory 1MiB")
  if(EXISTS ${dir})
    message(FATAL_ERROR "${case}: a refused run created ${dir}")
  endif()
endforeach()

# Bad values.
foreach(bad "12XB" "-1" "abc" "0" "1e30GiB" "2 GiB B")
  run_dwplan(2 out err chain ${small} --max-memory "${bad}" --out ${WORK}/bad --quiet)
  expect_contains("${err}" "--max-memory" "--max-memory '${bad}'")
endforeach()
if(EXISTS ${WORK}/bad)
  message(FATAL_ERROR "a bad --max-memory created its output directory")
endif()

# The model within a factor of 2 of the measured peak.
run_dwplan(0 out err chain --world fractal --depth 2 --out ${WORK}/chain2 --quiet)
foreach(case tree solve)
  run_dwplan(0 out err ${case} --chain ${WORK}/chain2 --depth 2 --max-memory 1GiB
             --out ${WORK}/${case} --quiet)
  file(READ ${WORK}/${case}/summary.json summary)
  string(JSON estimate GET "${summary}" memory estimate_bytes)
  string(JSON peak GET "${summary}" memory peak_rss_bytes)
  string(JSON ratio GET "${summary}" memory peak_over_estimate)
  string(JSON limit GET "${summary}" memory limit)
  string(JSON limit_bytes GET "${summary}" memory limit_bytes)
  # The smaller of --max-memory and MemAvailable (which other processes may have pushed lower).
  if(NOT (limit STREQUAL "--max-memory 1GiB" AND limit_bytes EQUAL 1073741824)
     AND NOT (limit STREQUAL "MemAvailable" AND limit_bytes LESS 1073741824))
    message(FATAL_ERROR "${case}: limit '${limit}' (${limit_bytes} B) in summary.json, expected "
                        "--max-memory 1GiB or a smaller MemAvailable")
  endif()
  message(STATUS "${case}, 2,500 states: estimate ${estimate} B, peak RSS ${peak} B, "
                 "peak / estimate ${ratio}")
  if(NOT SANITIZED AND (ratio LESS 0.5 OR ratio GREATER 2.0))
    message(FATAL_ERROR "${case}: the memory model is off by more than 2x: estimate ${estimate} B, "
                        "measured peak ${peak} B")
  endif()
endforeach()
