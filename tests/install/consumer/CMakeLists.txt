# A program outside the fringe tree that uses the installed engine.
cmake_minimum_required(VERSION 3.22)
project(fringe_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(fringe 0.1 REQUIRED)
add_executable(fringe_consumer main.cc)
target_link_libraries(fringe_consumer PRIVATE fringe::pipeline)
