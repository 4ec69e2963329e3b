find_package(GTest CONFIG QUIET)
if(NOT GTest_FOUND)
  find_package(GTest QUIET)
endif()
if(NOT GTest_FOUND)
  message(WARNING "GoogleTest not found: the C++ tests are not built "
                  "(Debian: apt-get install libgtest-dev; conda-forge: gtest)")
  return()
endif()
include(GoogleTest)

add_executable(gplvm_ik_tests
  test_blas.cpp
  test_kernel.cpp
  test_objective.cpp
  test_optimizers.cpp
  test_training.cpp
  test_io.cpp
  test_skeleton.cpp
  test_ik.cpp
  test_dynamics.cpp
  test_sparse.cpp
  test_topology.cpp
  test_velocity.cpp
  test_hierarchical.cpp
  test_pose_prior.cpp
)
target_link_libraries(gplvm_ik_tests PRIVATE gplvm_ik::gplvm_ik GTest::gtest_main gplvm_ik_warnings)
target_include_directories(gplvm_ik_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/cpp/src)
gtest_discover_tests(gplvm_ik_tests DISCOVERY_TIMEOUT 60)
