find_package(GTest QUIET)
if(NOT TARGET GTest::gtest_main)
  message(FATAL_ERROR "sqgrasp's C++ tests need GoogleTest: apt-get install libgtest-dev (or configure with -DSQGRASP_BUILD_TESTS=OFF)")
endif()
include(GoogleTest)
# One executable per test file, so a crash in one unit cannot hide the others.
file(GLOB SQGRASP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${SQGRASP_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE sqgrasp_core fcl GTest::gtest_main)
  # Tests may reach the core's internals (detail/) to check them against references.
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
  # The test files are mostly Eigen and GoogleTest templates whose -O2/-O3 code generation was half of
  # the tree's build time; the code under test is the core library, built with the project's flags.
  # (No -ffast-math anywhere, so the optimisation level does not change an IEEE result.)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${name} PRIVATE -O1)
  endif()
  target_compile_definitions(${name} PRIVATE
    SQGRASP_ORACLE_DIR="${PROJECT_SOURCE_DIR}/python/sqgrasp/data/graspit_oracle"
    SQGRASP_HANDS_DIR="${PROJECT_SOURCE_DIR}/python/sqgrasp/data/hands"
    SQGRASP_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()

# The fuzz smoke run (issue 10): a plain executable, run by CI under the sanitizer build with 10,000
# grasps; ctest runs a short version so every build exercises it.
add_executable(sqgrasp_fuzz_smoke ${PROJECT_SOURCE_DIR}/tests/fuzz/fuzz_smoke.cpp)
target_link_libraries(sqgrasp_fuzz_smoke PRIVATE sqgrasp_core)
add_test(NAME FuzzSmoke.Short COMMAND sqgrasp_fuzz_smoke 300 7)
