# The Python module aptk (pybind11), built when Debian's pybind11-dev and python3-dev are
# installed: importable from the build tree (PYTHONPATH=build/python) and installed into
# <prefix>/lib/python3/dist-packages/aptk.
if(EXISTS /usr/bin/python3 AND NOT Python_EXECUTABLE)
  set(Python_EXECUTABLE /usr/bin/python3)  # Debian's, whose numpy and h5py the tests use
endif()
find_package(Python COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG)
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(STATUS "pybind11 or the Python headers not found: the Python module is skipped")
  return()
endif()
pybind11_add_module(aptk_python MODULE
  src/acquisition.cpp
  src/common.cpp
  src/factorize.cpp
  src/imaging.cpp
  src/io.cpp
  src/module.cpp
  src/photometric.cpp
  src/reflectance.cpp
  src/transport.cpp
  src/view.cpp)
set_target_properties(aptk_python PROPERTIES
  OUTPUT_NAME _aptk
  LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/aptk"
  INSTALL_RPATH "$ORIGIN/../../..")
target_link_libraries(aptk_python PRIVATE aptk::core aptk::algorithms aptk::datasets aptk::acquisition aptk::view)
aptk_target_defaults(aptk_python)
configure_file(aptk/__init__.py "${CMAKE_CURRENT_BINARY_DIR}/aptk/__init__.py" COPYONLY)
set(APTK_PYTHON_DIR "${CMAKE_INSTALL_LIBDIR}/python3/dist-packages/aptk")
install(TARGETS aptk_python LIBRARY DESTINATION "${APTK_PYTHON_DIR}")
install(FILES aptk/__init__.py DESTINATION "${APTK_PYTHON_DIR}")
set(APTK_PYTHON_BUILD_DIR "${CMAKE_CURRENT_BINARY_DIR}" PARENT_SCOPE)
