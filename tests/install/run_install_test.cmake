# Installs the build tree into a fresh prefix, then builds and runs outside programs against
# it: tests/install/consumer/main.cpp and the README's library snippet, through
# find_package(aptk) in a project that sets no C++ standard, and the snippet again with plain
# g++ and `pkg-config --cflags --libs aptk` (no instruction-set flags), comparing both with
# the installed CLI's result on the same file.
file(REMOVE_RECURSE "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

run("cmake --install" ${CMAKE_COMMAND} --install "${BINARY_DIR}" --prefix "${prefix}")
if(NOT EXISTS "${prefix}/bin/aptk")
  message(FATAL_ERROR "the CLI was not installed")
endif()
run("the installed CLI" "${prefix}/bin/aptk" --version)

# The README's first C++ block, as a file.
file(READ "${SOURCE_DIR}/README.md" readme)
string(FIND "${readme}" "```cpp" start)
string(FIND "${readme}" "## The library" section)
if(start LESS 0 OR section LESS 0 OR start LESS section)
  message(FATAL_ERROR "README.md has no C++ block after '## The library'")
endif()
math(EXPR start "${start} + 7")
string(SUBSTRING "${readme}" ${start} -1 rest)
string(FIND "${rest}" "```" stop)
string(SUBSTRING "${rest}" 0 ${stop} snippet)
file(WRITE "${WORK_DIR}/readme.cpp" "${snippet}")

# 1. CMake, no standard set by the consumer.
run("configuring the consumer" ${CMAKE_COMMAND} -S "${SOURCE_DIR}/tests/install/consumer" -B "${WORK_DIR}/consumer"
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=Release -DSNIPPET=${WORK_DIR}/readme.cpp)
run("building the consumer" ${CMAKE_COMMAND} --build "${WORK_DIR}/consumer")
run("the consumer" "${WORK_DIR}/consumer/consumer")
if(NOT out MATCHES "singular values recovered" OR NOT out MATCHES "from the H-matrix" OR NOT out MATCHES "H² file round trip"
   OR NOT out MATCHES "symmetric photography: ")
  message(FATAL_ERROR "unexpected consumer output: ${out}")
endif()

# 2. pkg-config with plain g++: no -march, nothing but what aptk.pc says.
file(GLOB_RECURSE pc "${prefix}/*/aptk.pc")
if(NOT pc)
  message(FATAL_ERROR "aptk.pc was not installed")
endif()
get_filename_component(pcdir "${pc}" DIRECTORY)
set(ENV{PKG_CONFIG_PATH} "${pcdir}")
run("pkg-config --cflags" pkg-config --cflags aptk)
separate_arguments(cflags UNIX_COMMAND "${out}")
run("pkg-config --libs" pkg-config --libs aptk)
separate_arguments(libs UNIX_COMMAND "${out}")
if(NOT out MATCHES "${prefix}")
  message(FATAL_ERROR "aptk.pc is not relocatable: its libraries are not under ${prefix}: ${out}")
endif()
run("g++ with pkg-config" g++ -std=c++20 -O1 "${WORK_DIR}/readme.cpp" ${cflags} ${libs} -o "${WORK_DIR}/readme-pc")

# Both programs and the installed CLI on the same SVBRDF: the same W, bit for bit.
set(svbrdf "${WORK_DIR}/svbrdf.h5")
run("aptk dataset svbrdf" "${prefix}/bin/aptk" dataset svbrdf --width 16 --height 12 --lights 8 --views 2 -q -o "${svbrdf}")
run("aptk factor" "${prefix}/bin/aptk" factor --method nmf --rank 4 -q --no-pictures "${svbrdf}" -o "${WORK_DIR}/cli.h5")
file(MAKE_DIRECTORY "${WORK_DIR}/run-python")
foreach(program consumer/readme readme-pc)
  get_filename_component(name "${program}" NAME)
  file(MAKE_DIRECTORY "${WORK_DIR}/run-${name}")
  execute_process(COMMAND "${WORK_DIR}/${program}" "${svbrdf}" WORKING_DIRECTORY "${WORK_DIR}/run-${name}"
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc OR NOT out MATCHES "nmf-hals: ")
    message(FATAL_ERROR "the README snippet (${program}) failed (${rc}): ${out}\n${err}")
  endif()
  run("comparing ${program} with the CLI" /usr/bin/python3 -c
      "import h5py, numpy, sys; a = h5py.File(sys.argv[1])['W'][...]; b = h5py.File(sys.argv[2])['W'][...]; sys.exit(0 if numpy.array_equal(a, b) else 1)"
      "${WORK_DIR}/run-${name}/nmf.h5" "${WORK_DIR}/cli.h5")
endforeach()
# 3. Python, from the install prefix: the README's Python snippet, and its W against the CLI's.
if(EXISTS "${BINARY_DIR}/python/aptk")
  string(FIND "${readme}" "```python" start)
  math(EXPR start "${start} + 10")
  string(SUBSTRING "${readme}" ${start} -1 rest)
  string(FIND "${rest}" "```" stop)
  string(SUBSTRING "${rest}" 0 ${stop} snippet)
  file(WRITE "${WORK_DIR}/run-python/readme.py" "${snippet}
import numpy
assert numpy.array_equal(f.W, h5py.File('${WORK_DIR}/cli.h5')['W'][...]), 'W differs from the CLI'
")
  file(COPY "${svbrdf}" DESTINATION "${WORK_DIR}/run-python")
  file(GLOB_RECURSE module "${prefix}/*__init__.py")
  list(FILTER module INCLUDE REGEX "dist-packages/aptk/__init__.py$")
  get_filename_component(site "${module}" DIRECTORY)
  get_filename_component(site "${site}" DIRECTORY)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${site} /usr/bin/python3 readme.py
                  WORKING_DIRECTORY "${WORK_DIR}/run-python" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc OR NOT EXISTS "${WORK_DIR}/run-python/weights-0.png")
    message(FATAL_ERROR "the README's Python snippet failed from ${site} (${rc}): ${out}\n${err}")
  endif()
endif()
message(STATUS "install test passed: CMake (no standard), pkg-config (plain g++) and Python consumers agree with the CLI")
