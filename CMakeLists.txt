cmake_minimum_required(VERSION 3.18)
project(gplvm_ik VERSION 0.1.0 LANGUAGES CXX)

# Options. A plain `cmake -S . -B build` builds the C++ library and its tests;
# scikit-build-core (pip) turns on the Python module and turns the tests off.
if(DEFINED SKBUILD)
  set(_gplvm_ik_python_default ON)
  set(_gplvm_ik_tests_default OFF)
else()
  set(_gplvm_ik_python_default OFF)
  set(_gplvm_ik_tests_default ${PROJECT_IS_TOP_LEVEL})
endif()
option(GPLVM_IK_BUILD_PYTHON "Build the gplvm_ik._core Python module" ${_gplvm_ik_python_default})
option(GPLVM_IK_BUILD_TESTS "Build the GoogleTest suite (needs GTest)" ${_gplvm_ik_tests_default})
option(GPLVM_IK_BUILD_BENCH "Build the C++ benchmarks (needs google-benchmark)" OFF)
option(GPLVM_IK_WARNINGS_AS_ERRORS "Treat compiler warnings as errors in this project's targets" OFF)
option(GPLVM_IK_BUILD_FUZZ "Build the libFuzzer targets of the file readers (needs clang)" OFF)
set(GPLVM_IK_SANITIZE "" CACHE STRING
    "Sanitizers for this project's own targets (-fsanitize=...), e.g. address,undefined or thread")

if(NOT DEFINED CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Dependencies: Eigen (public, header-only), NLopt and LAPACK (private).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
if(NOT DEFINED BLA_VENDOR)
  # Prefer OpenBLAS (threaded, LAPACK-class speed); fall back to any LAPACK.
  set(BLA_VENDOR OpenBLAS)
  find_package(LAPACK QUIET)
  if(NOT LAPACK_FOUND)
    unset(BLA_VENDOR)
    find_package(LAPACK REQUIRED)
  endif()
else()
  find_package(LAPACK REQUIRED)
endif()
set(GPLVM_IK_BLA_VENDOR "${BLA_VENDOR}")

include(GNUInstallDirs)
# Where the C++ package (the "cpp" install component: headers, the library,
# the CMake config) goes. A plain install uses the GNU layout under the
# prefix; in a wheel (scikit-build-core installs into site-packages) it sits
# inside the Python package, gplvm_ik/{include,lib}, where
# gplvm_ik.cmake_dir() finds it and find_package's <prefix>/<name>*/lib/cmake
# search rule does too.
if(DEFINED SKBUILD)
  set(GPLVM_IK_INSTALL_INCLUDEDIR gplvm_ik/include)
  set(GPLVM_IK_INSTALL_LIBDIR gplvm_ik/lib)
else()
  set(GPLVM_IK_INSTALL_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR})
  set(GPLVM_IK_INSTALL_LIBDIR ${CMAKE_INSTALL_LIBDIR})
endif()

add_library(gplvm_ik
  cpp/src/blas.cpp
  cpp/src/kernel.cpp
  cpp/src/scaled_gplvm.cpp
  cpp/src/optimizers.cpp
  cpp/src/training_objective.cpp
  cpp/src/training.cpp
  cpp/src/io.cpp
  cpp/src/hierarchical.cpp
  cpp/src/hierarchical_training.cpp
  cpp/src/skeleton.cpp
  cpp/src/pose_likelihood.cpp
  cpp/src/pose_prior.cpp
  cpp/src/pose_prior_hierarchical.cpp
  cpp/src/ik_solver.cpp
  cpp/src/ik_bounds.cpp
  cpp/src/ik_goals.cpp
  cpp/src/ik_search.cpp
  cpp/src/ik_nlopt.cpp
  cpp/src/ik_reduced.cpp
  cpp/src/ik_projection.cpp
  cpp/src/ik_joint.cpp
  cpp/src/ik_reach.cpp
  cpp/src/ik_velocity.cpp
  cpp/src/ik_streams.cpp
  cpp/src/dls.cpp
  cpp/src/dynamics.cpp
  cpp/src/topology.cpp
  cpp/src/sparse_objective.cpp
  cpp/src/inducing.cpp
  cpp/src/detail/rbf.cpp
  cpp/src/detail/packed_symmetric.cpp
  cpp/src/detail/cross_product.cpp
)
add_library(gplvm_ik::gplvm_ik ALIAS gplvm_ik)
# The kernel fill's selects only vectorise when comparisons may not trap
# (this file raises no floating-point exceptions on purpose).
set_source_files_properties(cpp/src/detail/rbf.cpp PROPERTIES
  COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-fno-trapping-math>")
target_compile_features(gplvm_ik PUBLIC cxx_std_17)
set_target_properties(gplvm_ik PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_EXTENSIONS OFF
                                          EXPORT_NAME gplvm_ik)
target_include_directories(gplvm_ik
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
         $<INSTALL_INTERFACE:${GPLVM_IK_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
target_link_libraries(gplvm_ik PUBLIC Eigen3::Eigen PRIVATE NLopt::nlopt LAPACK::LAPACK)

# Warnings for this project's own targets only (no global flag edits).
add_library(gplvm_ik_warnings INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(gplvm_ik_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                                     -Wno-sign-conversion)
  if(GPLVM_IK_WARNINGS_AS_ERRORS)
    target_compile_options(gplvm_ik_warnings INTERFACE -Werror)
  endif()
elseif(MSVC)
  target_compile_options(gplvm_ik_warnings INTERFACE /W4 $<$<BOOL:${GPLVM_IK_WARNINGS_AS_ERRORS}>:/WX>)
endif()
target_link_libraries(gplvm_ik PRIVATE $<BUILD_INTERFACE:gplvm_ik_warnings>)

# Sanitizers for this project's targets only (the library, its tests and
# fuzzers), never a global flag edit; `make sanitize` sets them.
add_library(gplvm_ik_sanitizers INTERFACE)
if(GPLVM_IK_SANITIZE)
  target_compile_options(gplvm_ik_sanitizers INTERFACE -fsanitize=${GPLVM_IK_SANITIZE} -fno-omit-frame-pointer
                                                       -fno-sanitize-recover=all -g)
  target_link_options(gplvm_ik_sanitizers INTERFACE -fsanitize=${GPLVM_IK_SANITIZE})
endif()
target_link_libraries(gplvm_ik PUBLIC $<BUILD_INTERFACE:gplvm_ik_sanitizers>)

if(GPLVM_IK_BUILD_PYTHON)
  add_subdirectory(python/bindings)
endif()

if(GPLVM_IK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(GPLVM_IK_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(GPLVM_IK_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# Install and export: a C++ host writes find_package(gplvm_ik CONFIG REQUIRED).
# The wheel holds it too (pyproject's install.components: python and cpp).
include(CMakePackageConfigHelpers)
set(GPLVM_IK_CMAKE_DIR ${GPLVM_IK_INSTALL_LIBDIR}/cmake/gplvm_ik)
install(TARGETS gplvm_ik EXPORT gplvm_ikTargets
        ARCHIVE DESTINATION ${GPLVM_IK_INSTALL_LIBDIR} COMPONENT cpp
        LIBRARY DESTINATION ${GPLVM_IK_INSTALL_LIBDIR} COMPONENT cpp
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cpp
        INCLUDES DESTINATION ${GPLVM_IK_INSTALL_INCLUDEDIR})
install(DIRECTORY cpp/include/gplvm_ik DESTINATION ${GPLVM_IK_INSTALL_INCLUDEDIR} COMPONENT cpp)
install(EXPORT gplvm_ikTargets NAMESPACE gplvm_ik:: DESTINATION ${GPLVM_IK_CMAKE_DIR} COMPONENT cpp)
configure_package_config_file(cmake/gplvm_ikConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/gplvm_ikConfig.cmake INSTALL_DESTINATION ${GPLVM_IK_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gplvm_ikConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gplvm_ikConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/gplvm_ikConfigVersion.cmake
        DESTINATION ${GPLVM_IK_CMAKE_DIR} COMPONENT cpp)
