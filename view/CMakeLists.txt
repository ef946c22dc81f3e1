# aptk::view: aptk view's local web server (cpp-httplib, Debian's libcpp-httplib-dev) and
# its page (web/, plain HTML/JS/CSS compiled into the library).

set(APTK_WEB_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html
  ${CMAKE_CURRENT_SOURCE_DIR}/web/view.css
  ${CMAKE_CURRENT_SOURCE_DIR}/web/view.js
  ${CMAKE_CURRENT_SOURCE_DIR}/web/transport.js
  ${CMAKE_CURRENT_SOURCE_DIR}/web/shade_tree.js
  ${CMAKE_CURRENT_SOURCE_DIR}/web/factorization.js)
string(REPLACE ";" "|" APTK_WEB_FILE_LIST "${APTK_WEB_FILES}")  # one argument for cmake -P
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp "-DFILES=${APTK_WEB_FILE_LIST}"
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake
  DEPENDS ${APTK_WEB_FILES} ${PROJECT_SOURCE_DIR}/cmake/EmbedWebAssets.cmake
  COMMENT "Embedding aptk view's page"
  VERBATIM)

add_library(aptk_view
  src/factorization_content.cpp
  src/shade_tree_content.cpp
  src/transport_content.cpp
  src/view_content.cpp
  src/view_server.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
add_library(aptk::view ALIAS aptk_view)
set_target_properties(aptk_view PROPERTIES EXPORT_NAME view OUTPUT_NAME aptk_view)
target_include_directories(aptk_view
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(aptk_view
  PUBLIC aptk::core nlohmann_json::nlohmann_json
  PRIVATE aptk::algorithms aptk::acquisition PkgConfig::HTTPLIB)
aptk_target_defaults(aptk_view)

install(TARGETS aptk_view EXPORT aptkTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/aptk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
