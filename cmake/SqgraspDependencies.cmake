# Finds the Debian libraries the core links. Each failure names the Debian package that provides it.
include(CMakeFindDependencyMacro)
find_package(Threads REQUIRED)

find_package(Eigen3 3.3 QUIET NO_MODULE)
if(NOT TARGET Eigen3::Eigen)
  message(FATAL_ERROR "sqgrasp needs Eigen 3.3 or newer: apt-get install libeigen3-dev")
endif()

find_package(fcl QUIET)
if(NOT TARGET fcl)
  message(FATAL_ERROR "sqgrasp needs FCL 0.7: apt-get install libfcl-dev libccd-dev")
endif()

find_package(CGAL QUIET)
if(NOT TARGET CGAL::CGAL)
  message(FATAL_ERROR "sqgrasp needs CGAL 5 (with GMP and MPFR): apt-get install libcgal-dev libgmp-dev libmpfr-dev")
endif()

find_package(nlohmann_json 3 QUIET)
if(NOT TARGET nlohmann_json::nlohmann_json)
  message(FATAL_ERROR "sqgrasp needs nlohmann-json 3 to read hand files: apt-get install nlohmann-json3-dev")
endif()

# Debian's own Bullet CMake config is broken (see shared/reference/dependencies.md); pkg-config's
# double-precision variant is the reliable way in.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(SQGRASP_BULLET QUIET IMPORTED_TARGET bullet-float64)
endif()
if(NOT TARGET PkgConfig::SQGRASP_BULLET)
  message(FATAL_ERROR "sqgrasp needs Bullet (double precision, found with pkg-config): apt-get install libbullet-dev pkg-config")
endif()
if(NOT TARGET sqgrasp_bullet)
  add_library(sqgrasp_bullet INTERFACE IMPORTED)
  target_link_libraries(sqgrasp_bullet INTERFACE PkgConfig::SQGRASP_BULLET)
  target_compile_definitions(sqgrasp_bullet INTERFACE BT_USE_DOUBLE_PRECISION)
endif()
