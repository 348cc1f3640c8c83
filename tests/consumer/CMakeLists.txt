# A project of a libdirectlight user: it finds the installed package and links its targets.
cmake_minimum_required(VERSION 3.25)
project(directlight_consumer LANGUAGES CXX)
find_package(directlight 0.1 CONFIG REQUIRED COMPONENTS core io)
# The whole library: a scene file rendered.
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE directlight::directlight)
# The core alone: a scene built in code (check_core_alone.cmake checks what it loads).
add_executable(consumer_core core_main.cpp)
target_link_libraries(consumer_core PRIVATE directlight::core)
