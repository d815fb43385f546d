# A program that uses an installed flow4d-vk, as any project outside this repository would:
#   cmake -S examples/predict_window -B build-example -DCMAKE_PREFIX_PATH=<where flow4d is installed>
cmake_minimum_required(VERSION 3.20)
project(flow4d_predict_window LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(flow4d 0.1 REQUIRED)
add_executable(predict_window main.cpp)
target_link_libraries(predict_window PRIVATE flow4d::tools)  # flow4d::flow4d alone if you bring your own frames
