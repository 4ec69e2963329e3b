find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE
  module.cpp
  gplvm.cpp
  skeleton.cpp
  ik.cpp
)
target_link_libraries(_core PRIVATE gplvm_ik::gplvm_ik gplvm_ik_warnings)
install(TARGETS _core LIBRARY DESTINATION gplvm_ik COMPONENT python)
