cmake_minimum_required(VERSION 3.18)
project(sqgrasp VERSION 0.1.0 LANGUAGES CXX)

# One build for the C++ core, its GoogleTest units and (when Python is there) the pybind11 module.
# scikit-build-core sets SKBUILD; a plain `cmake -S . -B build` builds the library and its tests only.
set(SQGRASP_IS_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(SQGRASP_IS_TOP_LEVEL ON)
endif()
option(SQGRASP_BUILD_TESTS "Build the GoogleTest units (ctest)" ${SQGRASP_IS_TOP_LEVEL})
option(SQGRASP_BUILD_PYTHON "Build the pybind11 module sqgrasp._core" ${SKBUILD})
option(SQGRASP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(SqgraspDependencies)

if(SQGRASP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# The core library: every implementation file in cpp/src, one concept each.
file(GLOB_RECURSE SQGRASP_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/src/*.cpp)
add_library(sqgrasp_core STATIC ${SQGRASP_CORE_SOURCES})
add_library(sqgrasp::core ALIAS sqgrasp_core)
set_target_properties(sqgrasp_core PROPERTIES EXPORT_NAME core OUTPUT_NAME sqgrasp)
target_include_directories(sqgrasp_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(sqgrasp_core PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_options(sqgrasp_core PRIVATE -Wall -Wextra)
target_link_libraries(sqgrasp_core
  PUBLIC Eigen3::Eigen
  PRIVATE fcl CGAL::CGAL nlohmann_json::nlohmann_json sqgrasp_bullet Threads::Threads)
# Where the C++ core finds the hand files shipped with the package, when no path is given.
target_compile_definitions(sqgrasp_core PRIVATE
  SQGRASP_SOURCE_HANDS_DIR="${PROJECT_SOURCE_DIR}/python/sqgrasp/data/hands"
  SQGRASP_INSTALL_HANDS_DIR="${CMAKE_INSTALL_PREFIX}/share/sqgrasp/hands")

if(SQGRASP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(SQGRASP_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

# Install the library, headers, hand files and a CMake package so other C++ code can
# `find_package(sqgrasp)` and link `sqgrasp::core`. Skipped inside a Python wheel.
if(NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS sqgrasp_core EXPORT sqgraspTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY cpp/include/sqgrasp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY python/sqgrasp/data/hands/ DESTINATION ${CMAKE_INSTALL_DATADIR}/sqgrasp/hands)
  install(EXPORT sqgraspTargets NAMESPACE sqgrasp:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
  configure_package_config_file(cmake/sqgraspConfig.cmake.in
    ${PROJECT_BINARY_DIR}/sqgraspConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/sqgraspConfigVersion.cmake COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/sqgraspConfig.cmake ${PROJECT_BINARY_DIR}/sqgraspConfigVersion.cmake
    ${PROJECT_SOURCE_DIR}/cmake/SqgraspDependencies.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
endif()
