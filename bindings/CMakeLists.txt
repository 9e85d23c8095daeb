find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
# One file per topic (MuJoCo/coal style); module.cpp only calls each expose_*().
file(GLOB SQGRASP_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
pybind11_add_module(_core ${SQGRASP_BINDING_SOURCES})
target_link_libraries(_core PRIVATE sqgrasp_core)
install(TARGETS _core DESTINATION sqgrasp)
