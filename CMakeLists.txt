cmake_minimum_required(VERSION 3.18)
project(sqgrasp VERSION 0.1.0 LANGUAGES CXX)

# One build for the C++ core, its GoogleTest units and (when Python is there) the pybind11 module.
# scikit-build-core sets SKBUILD; a plain `cmake -S . -B build` builds and installs the library only.
# Tests are off by default so that an install build compiles the library alone (issue 23: the
# units and the fuzz target took 2 min 38 s of a plain build); the project's scripts turn them on.
option(SQGRASP_BUILD_TESTS "Build the GoogleTest units, the fuzz smoke run and the C++ example (ctest)" OFF)
option(SQGRASP_BUILD_PYTHON "Build the pybind11 module sqgrasp._core" ${SKBUILD})
option(SQGRASP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# A shared core keeps FCL, CGAL, Bullet and nlohmann-json inside it: a consumer's find_package needs
# only Eigen, the public headers' one dependency. The Python module links the core statically
# (a self-contained wheel); the code compiled is the same either way (position-independent).
set(SQGRASP_SHARED_DEFAULT ON)
if(SQGRASP_BUILD_PYTHON)
  set(SQGRASP_SHARED_DEFAULT OFF)
endif()
option(SQGRASP_SHARED "Build the core as a shared library (static: consumers need every dependency)" ${SQGRASP_SHARED_DEFAULT})
if(SQGRASP_SHARED AND SQGRASP_BUILD_PYTHON)
  message(FATAL_ERROR "SQGRASP_SHARED=ON with SQGRASP_BUILD_PYTHON=ON: the Python module needs the static core "
                      "(configure with -DSQGRASP_SHARED=OFF, or -DSQGRASP_BUILD_PYTHON=OFF for a C++-only build)")
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(SqgraspDependencies)
include(GNUInstallDirs)

if(SQGRASP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# The shipped Barrett hand, compiled in (HandModel::barrett() reads no file). Generated at build
# time, so an edit of barrett.json rebuilds it without a reconfigure.
set(SQGRASP_BARRETT_JSON ${PROJECT_SOURCE_DIR}/python/sqgrasp/data/hands/barrett.json)
set(SQGRASP_EMBEDDED_BARRETT ${PROJECT_BINARY_DIR}/generated/embedded_barrett_json.cpp)
add_custom_command(OUTPUT ${SQGRASP_EMBEDDED_BARRETT}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${SQGRASP_BARRETT_JSON} -DOUTPUT=${SQGRASP_EMBEDDED_BARRETT}
          -DNAMESPACE=sqgrasp::detail -DFUNCTION=embedded_barrett_json -P ${PROJECT_SOURCE_DIR}/cmake/SqgraspEmbedText.cmake
  DEPENDS ${SQGRASP_BARRETT_JSON} ${PROJECT_SOURCE_DIR}/cmake/SqgraspEmbedText.cmake
  COMMENT "Embedding barrett.json" VERBATIM)

# The core library: every implementation file in cpp/src, one concept each.
file(GLOB_RECURSE SQGRASP_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cpp/src/*.cpp)
if(SQGRASP_SHARED)
  add_library(sqgrasp_core SHARED ${SQGRASP_CORE_SOURCES} ${SQGRASP_EMBEDDED_BARRETT})
  # 0.x: every minor version may change the ABI.
  set_target_properties(sqgrasp_core PROPERTIES VERSION ${PROJECT_VERSION}
    SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
else()
  add_library(sqgrasp_core STATIC ${SQGRASP_CORE_SOURCES} ${SQGRASP_EMBEDDED_BARRETT})
endif()
add_library(sqgrasp::core ALIAS sqgrasp_core)
set_target_properties(sqgrasp_core PROPERTIES EXPORT_NAME core OUTPUT_NAME sqgrasp)
target_include_directories(sqgrasp_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(sqgrasp_core PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
target_compile_options(sqgrasp_core PRIVATE -Wall -Wextra)
target_link_libraries(sqgrasp_core
  PUBLIC Eigen3::Eigen
  PRIVATE fcl CGAL::CGAL nlohmann_json::nlohmann_json sqgrasp_bullet Threads::Threads ${CMAKE_DL_LIBS})
# Where HandModel::default_hands_dir() finds the installed hand files: a path relative to the binary
# that holds the core (the shared library, the Python module, or a statically linked program), so
# that a moved prefix finds its own files. No absolute path of the source tree or of the install
# prefix is compiled in.
if(SQGRASP_BUILD_PYTHON)
  set(SQGRASP_HANDS_DIR_FROM_BINARY "data/hands")  # sqgrasp/_core*.so beside sqgrasp/data/hands
elseif(SQGRASP_SHARED)
  file(RELATIVE_PATH SQGRASP_HANDS_DIR_FROM_BINARY ${CMAKE_INSTALL_FULL_LIBDIR} ${CMAKE_INSTALL_FULL_DATADIR}/sqgrasp/hands)
else()
  file(RELATIVE_PATH SQGRASP_HANDS_DIR_FROM_BINARY ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/sqgrasp/hands)
endif()
target_compile_definitions(sqgrasp_core PRIVATE SQGRASP_HANDS_DIR_FROM_BINARY="${SQGRASP_HANDS_DIR_FROM_BINARY}")

if(SQGRASP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
  # The README's C++ example, built against the in-tree target here and against an installed,
  # moved prefix by scripts/install_check.sh.
  add_subdirectory(examples/cpp)
  add_test(NAME Example.GraspSuperquadric COMMAND sqgrasp_example)
  set_tests_properties(Example.GraspSuperquadric PROPERTIES PASS_REGULAR_EXPRESSION "status: ok")
endif()

if(SQGRASP_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

# Install the library, headers, hand files and a CMake package so other C++ code can
# `find_package(sqgrasp)` and link `sqgrasp::core`. Skipped inside a Python wheel.
if(NOT SKBUILD)
  include(CMakePackageConfigHelpers)
  install(TARGETS sqgrasp_core EXPORT sqgraspTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  install(DIRECTORY cpp/include/sqgrasp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY python/sqgrasp/data/hands/ DESTINATION ${CMAKE_INSTALL_DATADIR}/sqgrasp/hands)
  install(EXPORT sqgraspTargets NAMESPACE sqgrasp:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
  # What a consumer's find_package must find: the shared core needs Eigen only (its public headers);
  # a static core also needs every library it links, at the consumer's link step.
  set(SQGRASP_CONFIG_FILES ${PROJECT_BINARY_DIR}/sqgraspConfig.cmake ${PROJECT_BINARY_DIR}/sqgraspConfigVersion.cmake)
  if(SQGRASP_SHARED)
    set(SQGRASP_CONFIG_DEPENDENCIES "find_dependency(Eigen3 3.3 NO_MODULE)")
  else()
    set(SQGRASP_CONFIG_DEPENDENCIES "include(\"\${CMAKE_CURRENT_LIST_DIR}/SqgraspDependencies.cmake\")")
    list(APPEND SQGRASP_CONFIG_FILES ${PROJECT_SOURCE_DIR}/cmake/SqgraspDependencies.cmake)
  endif()
  configure_package_config_file(cmake/sqgraspConfig.cmake.in
    ${PROJECT_BINARY_DIR}/sqgraspConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/sqgraspConfigVersion.cmake COMPATIBILITY SameMinorVersion)
  install(FILES ${SQGRASP_CONFIG_FILES} DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sqgrasp)
endif()
