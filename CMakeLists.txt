cmake_minimum_required(VERSION 3.25)
project(dwplan VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Multiscale stochastic optimal control with diffusion wavelets")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DWPLAN_NATIVE "Tune for the build machine's CPU (-march=native)" OFF)
option(DWPLAN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DWPLAN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DWPLAN_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(TBB REQUIRED CONFIG)
find_package(OpenMP REQUIRED)
find_package(nlohmann_json REQUIRED CONFIG)
find_package(nanoflann REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(SuiteSparse REQUIRED)
find_package(Spectra REQUIRED CONFIG)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARPACK REQUIRED IMPORTED_TARGET arpack)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

# Flags every dwplan target builds with (warnings, opt-in tuning, sanitizers).
add_library(dwplan_build_flags INTERFACE)
target_compile_options(dwplan_build_flags INTERFACE -Wall -Wextra -Wpedantic)
if(DWPLAN_NATIVE)
  target_compile_options(dwplan_build_flags INTERFACE -march=native)
endif()
if(DWPLAN_SANITIZE)
  target_compile_options(dwplan_build_flags INTERFACE -fsanitize=address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(dwplan_build_flags INTERFACE -fsanitize=address,undefined)
endif()
install(TARGETS dwplan_build_flags EXPORT dwplanTargets)

# dwplan_add_component(NAME SOURCES ... DEPENDS ...)
# One static library per phase of the framework; dwplan::dwplan links them all.
set(DWPLAN_COMPONENTS "")
function(dwplan_add_component name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPENDS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  add_library(dwplan::${name} ALIAS ${name})
  target_compile_features(${name} PUBLIC cxx_std_17)
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/core/include>
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/kernels/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${name} PUBLIC ${ARG_DEPENDS} PRIVATE $<BUILD_INTERFACE:dwplan_build_flags>)
  set(DWPLAN_COMPONENTS ${DWPLAN_COMPONENTS} ${name} PARENT_SCOPE)
endfunction()

# Phase (i): worlds, state sets, the fractal rooms dataset.
dwplan_add_component(dwplan_world
  SOURCES core/src/world.cpp core/src/world_json.cpp core/src/state_set.cpp core/src/fractal_world.cpp
  DEPENDS Eigen3::Eigen nlohmann_json::nlohmann_json)

# Phase (i): dynamics, kernel density, transition assembly, the Markov chain.
dwplan_add_component(dwplan_chain
  SOURCES core/src/dynamics.cpp core/src/markov_chain.cpp
          kernels/src/neighbour_index.cpp kernels/src/kernel_density.cpp
          kernels/src/transition_assembly.cpp
  DEPENDS dwplan_world Eigen3::Eigen TBB::tbb nanoflann::nanoflann)

# Output helpers shared by the command-line tool (atomic files, Matrix Market, JSON).
dwplan_add_component(dwplan_io
  SOURCES core/src/atomic_output.cpp core/src/matrix_market.cpp
  DEPENDS Eigen3::Eigen nlohmann_json::nlohmann_json)

# Phase (iii): the LMDP task, full-resolution Perron solvers, accuracy metrics, global planning.
dwplan_add_component(dwplan_planning
  SOURCES core/src/task.cpp core/src/linear_operator.cpp core/src/perron_common.cpp
          core/src/power_iteration.cpp core/src/arnoldi_solvers.cpp core/src/lanczos_solver.cpp
          core/src/shift_invert_solver.cpp core/src/planning_metrics.cpp
          core/src/multiscale_planner.cpp core/src/desirability_policy.cpp
  DEPENDS dwplan_chain dwplan_tree Eigen3::Eigen TBB::tbb Spectra::Spectra SuiteSparse::UMFPACK
          PkgConfig::ARPACK)

# Phase (ii): the diffusion wavelet tree, blocked sparse QR per level, save/load, localization.
dwplan_add_component(dwplan_tree
  SOURCES core/src/diffusion_wavelet_tree.cpp core/src/tree_io.cpp core/src/localization.cpp
          kernels/src/sparse_qr.cpp kernels/src/singular_value_count.cpp
  DEPENDS dwplan_chain Eigen3::Eigen TBB::tbb SuiteSparse::SPQR)

# Phase (iv): local planning (Algorithm 3): optimal transition, occupancy, wavelet scores,
# the augmented eigenproblem.
dwplan_add_component(dwplan_local
  SOURCES core/src/local_planner.cpp
  DEPENDS dwplan_planning dwplan_tree)

# Phase (v): passive transition from a continuous state, receding-horizon control, closed loop.
dwplan_add_component(dwplan_control
  SOURCES core/src/passive_transition.cpp core/src/receding_horizon.cpp core/src/closed_loop.cpp
  DEPENDS dwplan_chain dwplan_world Eigen3::Eigen TBB::tbb)

# Issue 6: Kronecker-structured operators and planning, the quadrotor's reduced model.
dwplan_add_component(dwplan_kronecker
  SOURCES core/src/kronecker_operator.cpp core/src/kronecker_planner.cpp
          core/src/kronecker_completion.cpp
          core/src/reduced_quadrotor.cpp core/src/quadrotor.cpp
          core/src/quadrotor_outer_loop.cpp core/src/quadrotor_tasks.cpp
  DEPENDS dwplan_planning dwplan_tree dwplan_chain dwplan_control)

add_library(dwplan INTERFACE)
add_library(dwplan::dwplan ALIAS dwplan)
target_link_libraries(dwplan INTERFACE ${DWPLAN_COMPONENTS})

add_subdirectory(apps)
if(DWPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DWPLAN_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Install and export the CMake package: find_package(dwplan) + dwplan::dwplan.
install(TARGETS dwplan ${DWPLAN_COMPONENTS} EXPORT dwplanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY core/include/dwplan kernels/include/dwplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(DWPLAN_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/dwplan)
install(EXPORT dwplanTargets NAMESPACE dwplan:: DESTINATION ${DWPLAN_CMAKE_DIR})
configure_package_config_file(cmake/dwplanConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/dwplanConfig.cmake INSTALL_DESTINATION ${DWPLAN_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/dwplanConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/dwplanConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/dwplanConfigVersion.cmake
              cmake/FindSuiteSparse.cmake
        DESTINATION ${DWPLAN_CMAKE_DIR})
