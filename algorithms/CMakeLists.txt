# aptk::algorithms: factorizations, tensor methods, clustering, fitting, H-matrices.
add_library(aptk_algorithms
  src/brdf_fit_io.cpp
  src/clustered_pca.cpp
  src/clustered_pca_io.cpp
  src/dipole_fit.cpp
  src/dipole_fit_io.cpp
  src/factorization.cpp
  src/factorization_io.cpp
  src/hmatrix/block_picture.cpp
  src/hmatrix/cluster_tree.cpp
  src/hmatrix/h2matrix.cpp
  src/hmatrix/hmatrix.cpp
  src/hmatrix/hmatrix_build.cpp
  src/hmatrix/cluster_tree_io.cpp
  src/hmatrix/h2matrix_io.cpp
  src/hmatrix/hmatrix_io.cpp
  src/hmatrix/block_tree.cpp
  src/hmatrix/hmatrix_arithmetic.cpp
  src/hmatrix/hmatrix_lu.cpp
  src/hmatrix/hmatrix_solve.cpp
  src/hmatrix/hmatrix_product.cpp
  src/hmatrix/kernels.cpp
  src/hmatrix/low_rank.cpp
  src/image_noise.cpp
  src/kmeans.cpp
  src/krylov.cpp
  src/lapack.cpp
  src/acls.cpp
  src/acls_constraints.cpp
  src/basis_brdf_stereo.cpp
  src/brdf_fit.cpp
  src/brdf_shapes.cpp
  src/svbrdf_fit.cpp
  src/ceres_log.cpp
  src/matching.cpp
  src/materials.cpp
  src/materials_io.cpp
  src/nmf.cpp
  src/multilinear.cpp
  src/nnls.cpp
  src/bounded_least_squares.cpp
  src/photometric_stereo.cpp
  src/photometric_stereo_io.cpp
  src/reflection_separation.cpp
  src/rti.cpp
  src/rti_io.cpp
  src/qp.cpp
  src/rbf.cpp
  src/rbf_io.cpp
  src/reflectance_sharing.cpp
  src/reflectance_sharing_io.cpp
  src/shade_tree.cpp
  src/shade_tree_edit.cpp
  src/shade_tree_fit.cpp
  src/svd.cpp
  src/tucker.cpp
  src/tucker_out_of_core.cpp
  src/short_side_svd.cpp)
add_library(aptk::algorithms ALIAS aptk_algorithms)
set_target_properties(aptk_algorithms PROPERTIES EXPORT_NAME algorithms OUTPUT_NAME aptk_algorithms)
target_include_directories(aptk_algorithms PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(aptk_algorithms
  PUBLIC aptk::core
  PRIVATE Spectra::Spectra Ceres::ceres flann::flann_cpp PkgConfig::LZ4 nlohmann_json::nlohmann_json)
aptk_target_defaults(aptk_algorithms)

install(TARGETS aptk_algorithms EXPORT aptkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/aptk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
