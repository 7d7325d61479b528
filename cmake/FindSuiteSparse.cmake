# FindSuiteSparse: Debian 12 ships SuiteSparse 5.12 without CMake config files.
# Defines imported targets SuiteSparse::SPQR, SuiteSparse::CHOLMOD, SuiteSparse::UMFPACK
# (each linking SuiteSparse::config, BLAS and LAPACK) and SuiteSparse_FOUND.
include(FindPackageHandleStandardArgs)
find_package(BLAS REQUIRED)
find_package(LAPACK REQUIRED)

find_path(SuiteSparse_INCLUDE_DIR NAMES SuiteSparseQR.hpp cholmod.h umfpack.h
          PATH_SUFFIXES suitesparse)

set(_dwplan_ss_libs suitesparseconfig amd camd colamd ccolamd cholmod spqr umfpack)
set(_dwplan_ss_vars)
foreach(lib IN LISTS _dwplan_ss_libs)
  find_library(SuiteSparse_${lib}_LIBRARY NAMES ${lib})
  list(APPEND _dwplan_ss_vars SuiteSparse_${lib}_LIBRARY)
endforeach()

find_package_handle_standard_args(SuiteSparse REQUIRED_VARS SuiteSparse_INCLUDE_DIR ${_dwplan_ss_vars})

if(SuiteSparse_FOUND AND NOT TARGET SuiteSparse::config)
  foreach(lib IN LISTS _dwplan_ss_libs)
    add_library(SuiteSparse::_${lib} UNKNOWN IMPORTED)
    set_target_properties(SuiteSparse::_${lib} PROPERTIES
      IMPORTED_LOCATION "${SuiteSparse_${lib}_LIBRARY}"
      INTERFACE_INCLUDE_DIRECTORIES "${SuiteSparse_INCLUDE_DIR}")
  endforeach()
  add_library(SuiteSparse::config INTERFACE IMPORTED)
  target_link_libraries(SuiteSparse::config INTERFACE SuiteSparse::_suitesparseconfig
                        ${LAPACK_LIBRARIES} ${BLAS_LIBRARIES})
  add_library(SuiteSparse::CHOLMOD INTERFACE IMPORTED)
  target_link_libraries(SuiteSparse::CHOLMOD INTERFACE SuiteSparse::_cholmod SuiteSparse::_amd
                        SuiteSparse::_camd SuiteSparse::_colamd SuiteSparse::_ccolamd
                        SuiteSparse::config)
  add_library(SuiteSparse::SPQR INTERFACE IMPORTED)
  target_link_libraries(SuiteSparse::SPQR INTERFACE SuiteSparse::_spqr SuiteSparse::CHOLMOD)
  add_library(SuiteSparse::UMFPACK INTERFACE IMPORTED)
  target_link_libraries(SuiteSparse::UMFPACK INTERFACE SuiteSparse::_umfpack SuiteSparse::CHOLMOD)
endif()
mark_as_advanced(SuiteSparse_INCLUDE_DIR ${_dwplan_ss_vars})
