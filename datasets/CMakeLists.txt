# aptk::datasets: synthetic SVBRDFs and transport scenes with ground truth.
add_library(aptk_datasets
  src/brdf_collection.cpp
  src/known_shape.cpp
  src/svbrdf.cpp
  src/symmetric_scene.cpp
  src/tensor.cpp
  src/transport_scene.cpp)
add_library(aptk::datasets ALIAS aptk_datasets)
set_target_properties(aptk_datasets PROPERTIES EXPORT_NAME datasets OUTPUT_NAME aptk_datasets)
target_include_directories(aptk_datasets PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(aptk_datasets PUBLIC aptk::core aptk::algorithms)
aptk_target_defaults(aptk_datasets)

install(TARGETS aptk_datasets EXPORT aptkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/aptk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
