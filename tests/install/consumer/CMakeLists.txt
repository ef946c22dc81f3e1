# An outside project that sets no C++ standard: aptk's targets carry C++20 and the
# definitions its binary interface needs. SNIPPET (optional) is a second program to build
# the same way (the README's library example).
cmake_minimum_required(VERSION 3.25)
project(aptk_consumer LANGUAGES CXX)
find_package(aptk 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE aptk::algorithms aptk::acquisition)
if(SNIPPET)
  add_executable(readme "${SNIPPET}")
  target_link_libraries(readme PRIVATE aptk::algorithms)
endif()
