# The smallest complete couplings in C, C++ and Fortran, built against an
# installed Calor client:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=PREFIX && cmake --build build
#   build/slab_c 127.0.0.1:50051 slab.toml
cmake_minimum_required(VERSION 3.16)
project(calor_examples C CXX Fortran)

find_package(Calor 0.2 REQUIRED)

add_executable(slab_c slab.c)
target_link_libraries(slab_c PRIVATE Calor::client)

add_executable(slab_c_static slab.c)
target_link_libraries(slab_c_static PRIVATE Calor::client_static)

add_executable(slab_cpp slab.cpp)
target_compile_features(slab_cpp PRIVATE cxx_std_17)
target_link_libraries(slab_cpp PRIVATE Calor::client)

add_executable(slab_f90 slab.f90)
target_link_libraries(slab_f90 PRIVATE Calor::fortran)

# The round trip through the C client (calor bench --coupling --client c=build/round_trip).
add_executable(round_trip round_trip.c)
target_link_libraries(round_trip PRIVATE Calor::client)

# A small real flow code: a gas duct over a Calor wall, checked by its energy
# balance and an independent steady state (build/gas_duct ADDR [SPACING]).
add_executable(gas_duct gas_duct.f90)
target_link_libraries(gas_duct PRIVATE Calor::fortran)
