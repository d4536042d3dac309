# The C++ and Fortran bindings' tests, built against an installed Calor
# client (tests/c_client.rs configures this in a clean folder):
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build
#   build/test_calor_cpp ADDR; build/test_calor_f90 ADDR
cmake_minimum_required(VERSION 3.16)
project(calor_binding_tests CXX Fortran)

find_package(Calor 0.2 REQUIRED)

add_executable(test_calor_cpp test_calor.cpp)
target_compile_features(test_calor_cpp PRIVATE cxx_std_17)
target_compile_options(test_calor_cpp PRIVATE -Wall -Wextra -Werror)
target_link_libraries(test_calor_cpp PRIVATE Calor::client)

add_executable(test_calor_f90 test_calor.f90)
target_compile_options(test_calor_f90 PRIVATE -std=f2008 -Wall)
target_link_libraries(test_calor_f90 PRIVATE Calor::fortran)
