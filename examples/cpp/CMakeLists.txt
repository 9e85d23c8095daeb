# A complete consumer of the installed library: test one Barrett grasp on a superquadric.
#   cmake -S examples/cpp -B build/example -DCMAKE_PREFIX_PATH=<the prefix sqgrasp was installed to>
#   cmake --build build/example && build/example/sqgrasp_example
# sqgrasp's own build adds this folder when SQGRASP_BUILD_TESTS is on; then the in-tree target is used.
cmake_minimum_required(VERSION 3.18)
project(sqgrasp_example LANGUAGES CXX)

if(NOT TARGET sqgrasp::core)
  find_package(sqgrasp 0.1 REQUIRED)
endif()

add_executable(sqgrasp_example grasp_superquadric.cpp)
target_compile_features(sqgrasp_example PRIVATE cxx_std_17)
target_link_libraries(sqgrasp_example PRIVATE sqgrasp::core)
