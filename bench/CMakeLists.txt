# brrdf-bench — Google Benchmark figures for the hot loops (core and the simulator's image
# formation), each bandwidth quoted against a STREAM-like triad measured in the same run
# (docs/performance.md).
find_package(benchmark REQUIRED)
add_executable(brrdf-bench core_bench.cpp sim_bench.cpp pca_bench.cpp render_bench.cpp)
target_link_libraries(brrdf-bench PRIVATE brrdf::core brrdf::sim brrdf::client benchmark::benchmark brrdf::options)
brrdf_optimize(brrdf-bench)

# brrdf-daemon-bench — brrdfd's figures, a plain timed run (docs/performance.md, "brrdfd: data
# path, control latency, memory"): frames → flushed HDF5, control-call latency under 20
# watchers, RSS over a full plan. Serves the simulator's GigE camera: not while [gige] tests run.
find_package(spdlog REQUIRED)
find_package(ZLIB REQUIRED)
add_executable(brrdf-daemon-bench daemon_bench.cpp)
target_link_libraries(brrdf-daemon-bench PRIVATE brrdf::daemon brrdf::store brrdf::sim HDF5::HDF5 ZLIB::ZLIB spdlog::spdlog
                      brrdf::options)
# --only abuse runs brrdfd as its own process (its RSS apart from the abusive clients').
target_compile_definitions(brrdf-daemon-bench PRIVATE BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials"
                           BRRDF_BRRDFD="$<TARGET_FILE:brrdfd>")
add_dependencies(brrdf-daemon-bench brrdfd)
brrdf_optimize(brrdf-daemon-bench)
