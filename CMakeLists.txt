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
option(DWPLAN_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; the fuzz preset)" OFF)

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
if(DWPLAN_FUZZ)  # libraries get the coverage hooks; tests/fuzz links libFuzzer into its targets
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "DWPLAN_FUZZ needs clang (libFuzzer), e.g. the fuzz preset")
  endif()
  target_compile_options(dwplan_build_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(dwplan_build_flags INTERFACE -fsanitize=address,undefined)
endif()
install(TARGETS dwplan_build_flags EXPORT dwplanTargets)

# dwplan_add_component(NAME SOURCES ... DEPENDS ...)
# One static library per phase of the framework; dwplan::dwplan links them all.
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
  set_property(GLOBAL APPEND PROPERTY DWPLAN_COMPONENTS ${name})
endfunction()

# One folder and one static library per phase, in the pipeline's order; each folder's
# CMakeLists.txt names its sources and the libraries below it. Includes run one way
# (scripts/check_layering.sh): error.hpp, io, kernels -> world -> chain -> tree -> planning ->
# local -> control -> quadrotor.
add_subdirectory(core/io)          # atomic output files, Matrix Market
add_subdirectory(kernels)          # parallel kernels: neighbours, KDE, transitions, sparse QR
add_subdirectory(core/world)       # phase (i): worlds, state sets, the fractal rooms dataset
add_subdirectory(core/chain)       # phase (i): dynamics and the Markov chain P
add_subdirectory(core/tree)        # phase (ii): the diffusion wavelet tree (Algorithm 1)
add_subdirectory(core/planning)    # phase (iii): LMDP, Perron solvers, Algorithm 2
add_subdirectory(core/local)       # phase (iv): local planning (Algorithm 3)
add_subdirectory(core/control)     # phase (v): receding-horizon control, the closed loop
add_subdirectory(core/quadrotor)   # Section VI-B: Kronecker operators, the quadrotor

get_property(DWPLAN_COMPONENTS GLOBAL PROPERTY DWPLAN_COMPONENTS)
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
# plan_assembly.hpp is the planners' shared bookkeeping, included only by their sources.
install(DIRECTORY core/include/dwplan kernels/include/dwplan DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        PATTERN plan_assembly.hpp EXCLUDE)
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
