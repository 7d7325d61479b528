# A user's project: proves that an installed dwplan is found and linked as documented.
cmake_minimum_required(VERSION 3.25)
project(dwplan_consumer LANGUAGES CXX)
find_package(dwplan REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE dwplan::dwplan)
