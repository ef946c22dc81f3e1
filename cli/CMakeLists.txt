# The aptk executable: one file per verb.
add_executable(aptk
  acquire.cpp
  brdf.cpp
  common.cpp
  compare.cpp
  compensate.cpp
  dataset.cpp
  factor.cpp
  fit.cpp
  fit_dipole.cpp
  hmatrix.cpp
  info.cpp
  interreflections.cpp
  main.cpp
  materials.cpp
  progress_bar.cpp
  rbf.cpp
  render.cpp
  ps.cpp
  ptm.cpp
  separate.cpp
  share.cpp
  symmetric.cpp
  tensor.cpp
  transport_common.cpp
  translucency.cpp
  tree.cpp
  view.cpp)
target_link_libraries(aptk PRIVATE aptk::core aptk::algorithms aptk::acquisition aptk::datasets aptk::view
  CLI11::CLI11 nlohmann_json::nlohmann_json)
aptk_target_defaults(aptk)
install(TARGETS aptk EXPORT aptkTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
