# aptk::core: tensors, HDF5 and image I/O, errors, progress, reflectance types.
configure_file(include/aptk/core/version.h.in
  "${CMAKE_CURRENT_BINARY_DIR}/include/aptk/core/version.h" @ONLY)

add_library(aptk_core
  src/atomic_file.cpp
  src/albedo.cpp
  src/allocator.cpp
  src/brdf_io.cpp
  src/brdf_model.cpp
  src/brdf_table.cpp
  src/communicator.cpp
  src/data_matrix.cpp
  src/dipole.cpp
  src/error.cpp
  src/frame.cpp
  src/h5file.cpp
  src/h5_chunk_writer.cpp
  src/h5_preflight.cpp
  src/h5_matrix_operator.cpp
  src/half_difference.cpp
  src/image.cpp
  src/image_exr.cpp
  src/image_png.cpp
  src/linear_operator.cpp
  src/mpi.cpp
  src/neural_brdf.cpp
  src/pictures.cpp
  src/plot.cpp
  src/progress.cpp
  src/render.cpp
  src/summary.cpp
  src/skinny_products.cpp
  src/provenance.cpp
  src/tensor.cpp)
add_library(aptk::core ALIAS aptk_core)
# The skinny kernels' AVX-512 variant: this file alone is compiled for AVX-512 (the rest keeps
# the build's flags, which turn AVX-512 off for g++ 12), and chosen at run time by the processor.
# Only where the building machine runs AVX-512 (a native build is for this machine anyway):
# the inline library code this file emits (std::vector, Eigen) is AVX-512 code, and the linker
# may pick that copy for the whole program.
include(CheckCXXSourceRuns)
if(APTK_NATIVE AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(CMAKE_REQUIRED_FLAGS -mavx512f)
  check_cxx_source_runs([=[
    #include <immintrin.h>
    int main() {
      if (!__builtin_cpu_supports("avx512f")) return 1;
      volatile double x = 2.0;
      __m512d v = _mm512_set1_pd(x);
      v = _mm512_fmadd_pd(v, v, v);
      double out[8];
      _mm512_storeu_pd(out, v);
      return out[3] == 6.0 ? 0 : 1;
    }]=] APTK_HOST_RUNS_AVX512)
  unset(CMAKE_REQUIRED_FLAGS)
  if(APTK_HOST_RUNS_AVX512)
    target_sources(aptk_core PRIVATE src/skinny_products_avx512.cpp)
    set_source_files_properties(src/skinny_products_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
    set_source_files_properties(src/skinny_products.cpp PROPERTIES COMPILE_DEFINITIONS APTK_SKINNY_AVX512)
  endif()
endif()
set_target_properties(aptk_core PROPERTIES EXPORT_NAME core OUTPUT_NAME aptk_core)
target_include_directories(aptk_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# EIGEN_USE_BLAS is public so every translation unit that sees Eigen through
# aptk instantiates the same (BLAS-backed) products.
# What every user of aptk compiles with: C++20 and Eigen's ABI as aptk fixes it (aptk/core/eigen.h).
target_compile_features(aptk_core PUBLIC cxx_std_20)
target_compile_definitions(aptk_core PUBLIC EIGEN_USE_BLAS EIGEN_MAX_ALIGN_BYTES=32)
target_link_libraries(aptk_core
  PUBLIC Eigen3::Eigen OpenBLAS::OpenBLAS OpenMP::OpenMP_CXX
  PRIVATE hdf5::hdf5 ZLIB::ZLIB PNG::PNG PkgConfig::XXHASH nlohmann_json::nlohmann_json)
if(OPENEXR_FOUND)
  target_compile_definitions(aptk_core PRIVATE APTK_HAVE_OPENEXR)
  target_link_libraries(aptk_core PRIVATE PkgConfig::OPENEXR)
endif()
if(APTK_WITH_MPI)
  # The C API only (the parallel HDF5 headers include mpi.h too).
  target_compile_definitions(aptk_core PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
  target_link_libraries(aptk_core PRIVATE MPI::MPI_C)
endif()
aptk_target_defaults(aptk_core)

install(TARGETS aptk_core EXPORT aptkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/aptk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/include/aptk/core/version.h"
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/aptk/core)
