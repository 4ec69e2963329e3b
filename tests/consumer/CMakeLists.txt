# A stand-alone C++ host: built against an *installed* gplvm_ik, exactly as a
# user's program would be (make test installs into a temporary prefix and
# points CMAKE_PREFIX_PATH at it).
cmake_minimum_required(VERSION 3.18)
project(gplvm_ik_consumer LANGUAGES CXX)
find_package(gplvm_ik CONFIG REQUIRED)
add_executable(gplvm_ik_consumer main.cpp)
target_link_libraries(gplvm_ik_consumer PRIVATE gplvm_ik::gplvm_ik)
target_compile_features(gplvm_ik_consumer PRIVATE cxx_std_17)
