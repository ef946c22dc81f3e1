# GoogleTest suites, one executable per layer, run through ctest.
find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

# Real measurements for the tests that check aptk on other people's data (never copied into
# the repository): a folder with photometric-stereo/ and measured-brdfs/. Default: the
# environment's APTK_REAL_DATA, else a shared/data folder beside the checkout; tests that need
# it say they are skipped when it is absent.
set(APTK_REAL_DATA "$ENV{APTK_REAL_DATA}" CACHE PATH "Folder of real measurements for tests (optional)")
if(NOT APTK_REAL_DATA AND EXISTS "${PROJECT_SOURCE_DIR}/../shared/data/photometric-stereo")
  get_filename_component(APTK_REAL_DATA "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
endif()

function(aptk_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES} test_util.cpp)
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    APTK_BINARY="$<TARGET_FILE:aptk>"
    APTK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    APTK_REAL_DATA="${APTK_REAL_DATA}")
  aptk_target_defaults(${name})
  # ctest runs two tests at once on two cores: OpenMP threads that spin while waiting
  # would starve the other test, so they sleep.
  # Labelled by suite (ctest -L aptk_core_tests), so that make test-sanitize can pick suites.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS ${name}
                       ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE")
endfunction()

aptk_test(aptk_core_tests
  SOURCES
    core/test_communicator.cpp
    core/test_data_matrix.cpp
    core/test_h5file.cpp
    core/test_image.cpp
    core/test_linear_operator.cpp
    core/test_neural_brdf.cpp
    core/test_reflectance.cpp
    core/test_tensor.cpp
  LIBS aptk::core)

aptk_test(aptk_algorithms_tests
  SOURCES
    algorithms/test_acls.cpp
    algorithms/test_bounded_least_squares.cpp
    algorithms/test_brdf_fit.cpp
    algorithms/test_dipole_fit.cpp
    algorithms/test_h2matrix.cpp
    algorithms/test_hmatrix.cpp
    algorithms/test_hmatrix_arithmetic.cpp
    algorithms/test_hmatrix_lu.cpp
    algorithms/test_kmeans.cpp
    algorithms/test_nmf.cpp
    algorithms/test_photometric_stereo.cpp
    algorithms/test_reflection_separation.cpp
    algorithms/test_rti.cpp
    algorithms/test_operators.cpp
    algorithms/test_result_io.cpp
    algorithms/test_rbf.cpp
    algorithms/test_reflectance_sharing.cpp
    algorithms/test_shade_tree.cpp
    algorithms/test_svbrdf_fit.cpp
    algorithms/test_svd.cpp
    algorithms/test_tucker.cpp
  LIBS aptk::algorithms aptk::datasets)

aptk_test(aptk_acquisition_tests
  SOURCES
    acquisition/test_acquisition.cpp
    acquisition/test_auto_exposure.cpp
    acquisition/test_colour.cpp
    acquisition/test_compensation.cpp
    acquisition/test_interreflections.cpp
    acquisition/test_symmetric.cpp
    acquisition/test_transport_io.cpp
    acquisition/test_translucency_scan.cpp
  LIBS aptk::acquisition aptk::datasets)

aptk_test(aptk_view_tests
  SOURCES
    view/test_view.cpp
  LIBS aptk::view aptk::algorithms aptk::acquisition aptk::datasets PkgConfig::HTTPLIB)

# aptk view in a real browser: Debian's Chromium driven by playwright-core (installed by
# scripts/install-deps into tests/browser/node_modules). Skipped, with the reason, when either
# is missing.
find_program(APTK_NODE node)
if(APTK_NODE)
  add_test(NAME browser.aptk_view
    COMMAND ${APTK_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/view.test.mjs
            --aptk $<TARGET_FILE:aptk> --work ${CMAKE_CURRENT_BINARY_DIR}/browser)
  set_tests_properties(browser.aptk_view PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 LABELS browser)
else()
  message(STATUS "node not found: the browser test of aptk view is skipped")
endif()

aptk_test(aptk_cli_tests
  SOURCES
    cli/test_cli.cpp
    cli/test_faults.cpp
  LIBS aptk::core aptk::datasets nlohmann_json::nlohmann_json)
add_dependencies(aptk_cli_tests aptk)

# The distributed algorithms against the serial ones, under mpirun (MPI builds).
if(APTK_WITH_MPI)
  find_program(APTK_MPIEXEC NAMES mpiexec mpirun REQUIRED)
  add_executable(aptk_mpi_tests mpi/test_distributed.cpp test_util.cpp)
  target_link_libraries(aptk_mpi_tests PRIVATE aptk::algorithms GTest::gtest)
  aptk_target_defaults(aptk_mpi_tests)
  # --oversubscribe: more processes than cores; the root flags let CI containers run it.
  set(APTK_MPIEXEC_FLAGS --oversubscribe --allow-run-as-root)
  # The CLI under mpirun: each case starts its own job.
  add_executable(aptk_mpi_cli_tests mpi/test_mpi_cli.cpp test_util.cpp)
  target_link_libraries(aptk_mpi_cli_tests PRIVATE aptk::core GTest::gtest GTest::gtest_main)
  target_compile_definitions(aptk_mpi_cli_tests PRIVATE
    APTK_BINARY="$<TARGET_FILE:aptk>" APTK_MPIEXEC="${APTK_MPIEXEC}")
  aptk_target_defaults(aptk_mpi_cli_tests)
  add_dependencies(aptk_mpi_cli_tests aptk)
  gtest_discover_tests(aptk_mpi_cli_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS mpi TIMEOUT 300)
  foreach(np 1 2 3)
    add_test(NAME mpi_distributed_np${np}
      COMMAND ${APTK_MPIEXEC} ${APTK_MPIEXEC_FLAGS} -np ${np} $<TARGET_FILE:aptk_mpi_tests>)
    set_tests_properties(mpi_distributed_np${np} PROPERTIES
      LABELS mpi TIMEOUT 300 ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
  endforeach()
endif()

# h5py reads aptk's files as plain numpy arrays (skipped where h5py is missing).
add_test(NAME h5py_reads_aptk_files
  COMMAND ${CMAKE_COMMAND} -E env APTK=$<TARGET_FILE:aptk>
          /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/scripts/h5py_reads.sh)
set_tests_properties(h5py_reads_aptk_files PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)

# An outside project finds the installed package and links aptk::algorithms (not in a
# sanitizer build, whose static libraries need the sanitizer runtimes in every consumer).
if(NOT APTK_SANITIZE)
  add_test(NAME install_and_find_package
    COMMAND ${CMAKE_COMMAND}
      -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-test
      -P ${CMAKE_CURRENT_SOURCE_DIR}/install/run_install_test.cmake)
  set_tests_properties(install_and_find_package PROPERTIES TIMEOUT 600)
endif()

# The Python module under pytest (Debian's python3-pytest), when it was built.
if(TARGET aptk_python)
  add_test(NAME python_module
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${APTK_PYTHON_BUILD_DIR} APTK=$<TARGET_FILE:aptk>
            OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_module PROPERTIES TIMEOUT 600)
endif()

add_subdirectory(fuzz)
