# aptk::acquisition: devices, patterns, frame processing, planners, transports.
add_library(aptk_acquisition
  src/acquire_transport.cpp
  src/auto_exposure.cpp
  src/compensation.cpp
  src/interreflections.cpp
  src/device.cpp
  src/dual_photography.cpp
  src/dual_photography_refit.cpp
  src/folder_device.cpp
  src/frame_pipeline.cpp
  src/patterns.cpp
  src/pixel_hierarchy.cpp
  src/planner.cpp
  src/simulated_rig.cpp
  src/symmetric_photography.cpp
  src/transport.cpp
  src/translucency_scan.cpp
  src/transport_io.cpp
  src/journal.cpp)
add_library(aptk::acquisition ALIAS aptk_acquisition)
set_target_properties(aptk_acquisition PROPERTIES EXPORT_NAME acquisition OUTPUT_NAME aptk_acquisition)
target_include_directories(aptk_acquisition PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(aptk_acquisition PUBLIC aptk::core aptk::algorithms aptk::datasets)
aptk_target_defaults(aptk_acquisition)

install(TARGETS aptk_acquisition EXPORT aptkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/aptk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
