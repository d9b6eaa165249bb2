# A downstream project: find the installed cml package and use the core and io targets.
cmake_minimum_required(VERSION 3.25)
project(cml_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(cml REQUIRED)
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE cml::cml cml::io)
