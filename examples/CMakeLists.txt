# The examples as a user's own project: copy this folder, point CMAKE_PREFIX_PATH at an installed
# dwplan (cmake --install build/release --prefix /your/prefix) and build:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/your/prefix && cmake --build build-examples
#   build-examples/fractal_pipeline datasets/worlds/two_rooms.json
#   build-examples/kronecker_model
# tests/consumer/run_consumer.cmake builds and runs both against the installed package.
cmake_minimum_required(VERSION 3.25)
project(dwplan_examples LANGUAGES CXX)
find_package(dwplan REQUIRED)
add_executable(fractal_pipeline fractal_pipeline.cpp)
target_link_libraries(fractal_pipeline PRIVATE dwplan::dwplan)
add_executable(kronecker_model kronecker_model.cpp)
target_link_libraries(kronecker_model PRIVATE dwplan::dwplan)
