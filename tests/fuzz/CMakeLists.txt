# libFuzzer targets for the parsers of untrusted bytes (model, hierarchical
# model and skeleton files); clang only. `make fuzz` builds them with the library instrumented
# (GPLVM_IK_SANITIZE=address,undefined,fuzzer-no-link).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GPLVM_IK_BUILD_FUZZ needs clang (libFuzzer); configure with CMAKE_CXX_COMPILER=clang++")
endif()
foreach(target fuzz_model_file fuzz_skeleton_file fuzz_hierarchical_file)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE gplvm_ik::gplvm_ik gplvm_ik_warnings)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
