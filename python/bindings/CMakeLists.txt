find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE
  module.cpp
  gplvm.cpp
  skeleton.cpp
  ik.cpp
  sparse.cpp
  hierarchical.cpp
)
target_link_libraries(_core PRIVATE gplvm_ik::gplvm_ik gplvm_ik_warnings)
install(TARGETS _core LIBRARY DESTINATION gplvm_ik COMPONENT python)

# Type stubs: _core.pyi, generated from the built module by pybind11-stubgen
# (a build requirement in pyproject.toml) and installed beside it, with the
# package's py.typed, so type checkers and IDEs see the bindings' signatures.
execute_process(COMMAND ${Python_EXECUTABLE} -c "import pybind11_stubgen"
                RESULT_VARIABLE _gplvm_ik_no_stubgen OUTPUT_QUIET ERROR_QUIET)
if(_gplvm_ik_no_stubgen)
  message(WARNING "pybind11-stubgen is not installed for ${Python_EXECUTABLE}: "
                  "gplvm_ik._core is built without type stubs (pip install pybind11-stubgen)")
else()
  set(_stage ${CMAKE_CURRENT_BINARY_DIR}/stub_stage)
  set(_stubs ${CMAKE_CURRENT_BINARY_DIR}/stubs)
  # The module is imported alone (an empty gplvm_ik package beside it), so
  # the stubs describe the bindings, not whatever gplvm_ik is installed;
  # generate_stubs.py puts that stage before the inherited path, not instead.
  add_custom_command(TARGET _core POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${_stage} ${_stubs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${_stage}/gplvm_ik
    COMMAND ${CMAKE_COMMAND} -E touch ${_stage}/gplvm_ik/__init__.py
    COMMAND ${CMAKE_COMMAND} -E copy $<TARGET_FILE:_core> ${_stage}/gplvm_ik/
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/generate_stubs.py ${_stage} ${_stubs}
    COMMENT "Generating the type stubs gplvm_ik/_core.pyi"
    VERBATIM)
  install(FILES ${_stubs}/gplvm_ik/_core.pyi DESTINATION gplvm_ik COMPONENT python)
endif()
