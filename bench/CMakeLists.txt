# Google Benchmark kernels (micro-benchmarks). End-to-end figures live in `sculptbench bench`.
add_executable(sb_bench_kernels kernels_runtime.cpp kernels_mesh.cpp)
target_link_libraries(sb_bench_kernels PRIVATE sb::haptics sb::modeling benchmark::benchmark
                                               benchmark::benchmark_main sb::warnings)
