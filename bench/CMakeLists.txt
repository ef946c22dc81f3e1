# Google Benchmark suites (one file per algorithm) and the peer runner.
# Large sizes live here, never in tests/.
function(aptk_bench name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE aptk::algorithms aptk::acquisition aptk::datasets benchmark::benchmark)
  aptk_target_defaults(${name})
endfunction()

aptk_bench(bench_factorization bench_factorization.cpp)
aptk_bench(bench_brdf bench_brdf.cpp)
aptk_bench(bench_hmatrix bench_hmatrix.cpp)
aptk_bench(bench_shade_tree bench_shade_tree.cpp)
aptk_bench(bench_acquisition bench_acquisition.cpp)
aptk_bench(bench_symmetric bench_symmetric.cpp)
if(APTK_WITH_MPI)  # run under mpirun: docs/scaling.md
  aptk_bench(bench_distributed bench_distributed.cpp)
endif()

# Plots the bench scripts' tables (bench/mpi_bytes.sh).
add_executable(plot_table plot_table.cpp)
target_link_libraries(plot_table PRIVATE aptk::core)
aptk_target_defaults(plot_table)

add_executable(aptk_peer_runner peers/peer_runner.cpp)
target_link_libraries(aptk_peer_runner PRIVATE aptk::algorithms CLI11::CLI11 nlohmann_json::nlohmann_json)
aptk_target_defaults(aptk_peer_runner)
