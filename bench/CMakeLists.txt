find_package(benchmark REQUIRED)
add_executable(gplvm_ik_bench_cpp cpp/bench_kinematics.cpp cpp/bench_objective.cpp)
target_link_libraries(gplvm_ik_bench_cpp PRIVATE gplvm_ik::gplvm_ik benchmark::benchmark benchmark::benchmark_main gplvm_ik_warnings)
