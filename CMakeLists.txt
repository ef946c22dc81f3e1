cmake_minimum_required(VERSION 3.25)
project(aptk
  VERSION 0.1.0
  DESCRIPTION "Appearance and transport toolkit: factorize captured reflectance, represent and acquire light transport"
  LANGUAGES C CXX)

# ---------------------------------------------------------------------------
# Options (documented defaults)
option(APTK_BUILD_TESTS "Build the GoogleTest suites (ctest)" ON)
option(APTK_BUILD_BENCH "Build the Google Benchmark suites in bench/" ON)
option(APTK_NATIVE "Optimize for the building machine (-march=native)" ON)
option(APTK_WITH_OPENEXR "Read and write OpenEXR images when OpenEXR is found" ON)
option(BUILD_SHARED_LIBS "Build aptk's libraries as shared objects" ON)
# Distributed factorizations under mpirun (docs/scaling.md): Debian's OpenMPI and
# the OpenMPI build of HDF5. Off by default: the default build needs no MPI.
option(APTK_WITH_MPI "Build the distributed (MPI) algorithms and run the CLI under mpirun" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(APTK_CCACHE ccache)
if(APTK_CCACHE)
  set(CMAKE_C_COMPILER_LAUNCHER "${APTK_CCACHE}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${APTK_CCACHE}")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

# Build-tree binaries find the build-tree libraries; installed ones look next door.
file(RELATIVE_PATH _aptk_bin_to_lib
  "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_LIBDIR}")
set(CMAKE_INSTALL_RPATH "$ORIGIN/${_aptk_bin_to_lib}")

# ---------------------------------------------------------------------------
# Dependencies: Debian's packages only (scripts/install-deps installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(spectra REQUIRED CONFIG)
include(AptkOpenBLAS)                 # OpenBLAS::OpenBLAS, the OpenMP build
find_package(OpenMP REQUIRED COMPONENTS CXX)
if(APTK_WITH_MPI)
  find_package(MPI REQUIRED COMPONENTS C)
  set(HDF5_PREFER_PARALLEL TRUE)   # one HDF5 per process: the MPI-IO capable build
endif()
find_package(HDF5 REQUIRED COMPONENTS C)
if(APTK_WITH_MPI AND NOT HDF5_IS_PARALLEL)
  message(WARNING "APTK_WITH_MPI: the HDF5 found is not the parallel build; ranks read their hyperslabs independently either way")
endif()
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(Ceres REQUIRED)
find_package(flann REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(nlohmann_json 3.10 REQUIRED CONFIG)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)   # flann's headers include lz4.h
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # aptk view's server (libcpp-httplib-dev)
if(APTK_WITH_OPENEXR)
  # pkg-config rather than the CMake config: Debian 12's Imath config names a missing Python module.
  pkg_check_modules(OPENEXR IMPORTED_TARGET OpenEXR)
endif()

# ---------------------------------------------------------------------------
# Warnings and optimization, applied to aptk's own targets only.
add_library(aptk_build_flags INTERFACE)
target_compile_options(aptk_build_flags INTERFACE -Wall -Wextra -Wno-unknown-pragmas)
# Eigen 3.4 with g++ 12 trips -Wmaybe-uninitialized and -Warray-bounds inside
# Eigen's own headers; those are false positives in code we do not own.
target_compile_options(aptk_build_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized -Wno-array-bounds -Wno-stringop-overflow -Wno-restrict>)

# Instruction set: APTK_NATIVE compiles aptk's own code for this machine. The flags
# stay private: the binary interface does not depend on them, because Eigen's
# alignment is fixed at 32 bytes for aptk and its users alike (EIGEN_MAX_ALIGN_BYTES,
# exported with aptk::core and in aptk.pc; aptk/core/eigen.h), so a consumer
# compiled with plain flags links safely (package builds may still say -DAPTK_NATIVE=OFF).
# g++ 12 miscompiles some initializer lists with AVX-512 SLP vectorization
# (a std::vector<double>{0.1, 0.1, 0.1, 0.0} read back as all 0.1), so AVX-512
# stays off with g++ < 13.
set(APTK_ARCH_FLAGS "")
if(APTK_NATIVE)
  set(APTK_ARCH_FLAGS -march=native)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    list(APPEND APTK_ARCH_FLAGS -mno-avx512f)
  endif()
endif()

target_compile_options(aptk_build_flags INTERFACE ${APTK_ARCH_FLAGS})

# Sanitizers (make test-sanitize): AddressSanitizer and UndefinedBehaviorSanitizer on
# every target of the build, tests included; an undefined behaviour stops the program.
# APTK_FUZZ (clang only) also instruments for coverage and builds the libFuzzer
# harnesses of tests/fuzz.
option(APTK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(APTK_FUZZ "Build the libFuzzer harnesses (clang; implies APTK_SANITIZE)" OFF)
if(APTK_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "APTK_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-16")
  endif()
  set(APTK_SANITIZE ON)
endif()
if(APTK_SANITIZE)
  set(APTK_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  if(APTK_FUZZ)
    list(APPEND APTK_SANITIZER_FLAGS -fsanitize=fuzzer-no-link)
  endif()
  add_compile_options(${APTK_SANITIZER_FLAGS})
  add_link_options(-fsanitize=address,undefined)
endif()

function(aptk_target_defaults target)
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:aptk_build_flags>)
endfunction()

# ---------------------------------------------------------------------------
add_subdirectory(lib)
add_subdirectory(algorithms)
add_subdirectory(datasets)
add_subdirectory(acquisition)
add_subdirectory(view)
add_subdirectory(cli)
option(APTK_BUILD_PYTHON "Build the Python module when pybind11 is installed" ON)
if(APTK_BUILD_PYTHON)
  add_subdirectory(python)
endif()

if(APTK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(APTK_BUILD_BENCH)
  find_package(benchmark CONFIG)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found: bench/ is skipped")
  endif()
endif()

# ---------------------------------------------------------------------------
# Install: headers, libraries, CLI, exported CMake package and pkg-config file.
install(EXPORT aptkTargets
  NAMESPACE aptk::
  FILE aptkTargets.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/aptk)
configure_package_config_file(cmake/aptkConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/aptkConfig.cmake"
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/aptk)
write_basic_package_version_file(
  "${CMAKE_CURRENT_BINARY_DIR}/aptkConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES
  "${CMAKE_CURRENT_BINARY_DIR}/aptkConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/aptkConfigVersion.cmake"
  cmake/AptkOpenBLAS.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/aptk)
# aptk.pc is relocatable: its prefix is found from the file's own place (${pcfiledir}).
file(RELATIVE_PATH APTK_PC_TO_PREFIX "${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig" "${CMAKE_INSTALL_PREFIX}")
string(REGEX REPLACE "/$" "" APTK_PC_TO_PREFIX "${APTK_PC_TO_PREFIX}")
get_target_property(APTK_OPENBLAS_LIBRARY OpenBLAS::OpenBLAS INTERFACE_LINK_LIBRARIES)
get_filename_component(APTK_OPENBLAS_DIR "${APTK_OPENBLAS_LIBRARY}" DIRECTORY)
configure_file(cmake/aptk.pc.in "${CMAKE_CURRENT_BINARY_DIR}/aptk.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/aptk.pc"
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
