# Fuzzing harnesses for every file aptk reads (docs/robustness.md).
#
# Every build: each harness is replayed over its corpus (corpus/NAME) by ctest
# (fuzz_smoke.NAME), so the inputs that once found a bug keep being checked.
# APTK_FUZZ builds (clang, make test-sanitize / make fuzz): each harness is also a
# libFuzzer executable aptk_fuzz_NAME, and ctest fuzzes each for a few seconds
# from its corpus (fuzz_run.NAME), writing what it finds under the build folder.
set(APTK_FUZZ_HARNESSES
  h5_dataset h5_raw factorization tucker transport hmatrix h2matrix shade_tree sharing journal frames merl rti)
set(APTK_FUZZ_SMOKE_SECONDS 5 CACHE STRING "Seconds each libFuzzer harness runs in ctest (APTK_FUZZ)")

add_library(aptk_fuzz_support STATIC h5_recipe.cpp)
target_include_directories(aptk_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(aptk_fuzz_support PUBLIC aptk::acquisition aptk::algorithms PRIVATE hdf5::hdf5)
aptk_target_defaults(aptk_fuzz_support)

add_executable(aptk_fuzz_recipe recipe_tool.cpp)
target_link_libraries(aptk_fuzz_recipe PRIVATE aptk_fuzz_support)
aptk_target_defaults(aptk_fuzz_recipe)

# Every harness executable, for builds that want them alone (make test-sanitize in CI).
add_custom_target(aptk_fuzzers)
foreach(name IN LISTS APTK_FUZZ_HARNESSES)
  set(corpus "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}")
  add_executable(aptk_fuzz_replay_${name} fuzz_${name}.cpp replay_main.cpp)
  add_dependencies(aptk_fuzzers aptk_fuzz_replay_${name})
  target_link_libraries(aptk_fuzz_replay_${name} PRIVATE aptk_fuzz_support)
  aptk_target_defaults(aptk_fuzz_replay_${name})
  add_test(NAME fuzz_smoke.${name} COMMAND aptk_fuzz_replay_${name} "${corpus}")
  set_tests_properties(fuzz_smoke.${name} PROPERTIES TIMEOUT 120 LABELS fuzz)

  if(APTK_FUZZ)
    add_executable(aptk_fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(aptk_fuzz_${name} PRIVATE aptk_fuzz_support)
    target_link_options(aptk_fuzz_${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(aptk_fuzzers aptk_fuzz_${name})
    aptk_target_defaults(aptk_fuzz_${name})
    set(found "${CMAKE_CURRENT_BINARY_DIR}/found/${name}")
    file(MAKE_DIRECTORY "${found}")
    # New inputs go to the first folder (the build's); the corpus in the source tree is only read.
    add_test(NAME fuzz_run.${name}
      COMMAND aptk_fuzz_${name} "${found}" "${corpus}" -max_total_time=${APTK_FUZZ_SMOKE_SECONDS}
              -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 -print_final_stats=1
              -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/found/${name}-)
    # As scripts/run-fuzzers runs them: failed allocations reach libhdf5 and OpenEXR as NULL.
    set_tests_properties(fuzz_run.${name} PROPERTIES TIMEOUT 300 LABELS fuzz
      ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE;ASAN_OPTIONS=allocator_may_return_null=1")
  endif()
endforeach()
