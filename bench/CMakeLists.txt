# brrdf-bench — Google Benchmark figures for the hot loops (core and the simulator's image
# formation), each bandwidth quoted against a STREAM-like triad measured in the same run
# (docs/performance.md).
find_package(benchmark REQUIRED)
add_executable(brrdf-bench core_bench.cpp sim_bench.cpp pca_bench.cpp)
target_link_libraries(brrdf-bench PRIVATE brrdf::core brrdf::sim benchmark::benchmark brrdf::options)
brrdf_optimize(brrdf-bench)
