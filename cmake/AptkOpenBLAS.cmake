# Defines OpenBLAS::OpenBLAS for the OpenMP build of OpenBLAS (Debian's
# libopenblas-openmp-dev). With the OpenMP build, a BLAS call made inside an
# OpenMP parallel region runs single-threaded, so aptk's own OpenMP loops and
# OpenBLAS never oversubscribe the cores.
if(NOT TARGET OpenBLAS::OpenBLAS)
  find_package(OpenBLAS CONFIG QUIET)
  if(OpenBLAS_LIBRARIES AND OpenBLAS_INCLUDE_DIRS MATCHES "openmp")
    set(_aptk_openblas "${OpenBLAS_LIBRARIES}")
  else()
    find_library(_aptk_openblas NAMES openblas
      PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/openblas-openmp
      NO_DEFAULT_PATH)
    if(NOT _aptk_openblas)
      find_library(_aptk_openblas NAMES openblas)
    endif()
  endif()
  if(NOT _aptk_openblas)
    message(FATAL_ERROR "OpenBLAS not found: install Debian's libopenblas-openmp-dev (scripts/install-deps)")
  endif()
  add_library(OpenBLAS::OpenBLAS INTERFACE IMPORTED)
  set_target_properties(OpenBLAS::OpenBLAS PROPERTIES INTERFACE_LINK_LIBRARIES "${_aptk_openblas}")
  unset(_aptk_openblas)
endif()
