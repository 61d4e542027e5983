# Fuzz targets: every parser of bytes from outside (docs/fuzzing.md). Each target is one
# LLVMFuzzerTestOneInput with a seed corpus in corpus/<name>.
#   BRRDF_FUZZ=ON (clang): libFuzzer binaries; ctest runs each for BRRDF_FUZZ_SECONDS from its
#     seeds under ASan + UBSan (deploy/run-tests.sh does, in build-fuzz/).
#   otherwise (g++, every other build): the same targets linked with replay_main.cpp, and ctest
#     replays each seed corpus — so an input that once crashed, once added to corpus/, is
#     checked by every build from then on (under the sanitizers in build-sanitize/).
find_package(PkgConfig REQUIRED)
pkg_check_modules(FUZZ_MODBUS REQUIRED IMPORTED_TARGET libmodbus)
find_package(Threads REQUIRED)

set(BRRDF_FUZZ_SECONDS 20 CACHE STRING "How long ctest runs each libFuzzer target (BRRDF_FUZZ=ON)")
add_custom_target(brrdf_fuzz_targets)

function(brrdf_fuzz_target name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  set(target fuzz_${name})
  add_executable(${target} fuzz_${name}.cpp)
  target_link_libraries(${target} PRIVATE ${F_LIBS} brrdf::options)
  add_dependencies(brrdf_fuzz_targets ${target})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(BRRDF_FUZZ)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
    add_test(NAME "fuzz: ${name} for ${BRRDF_FUZZ_SECONDS} s from its seeds"
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:${target}> ${corpus}
                     ${BRRDF_FUZZ_SECONDS} ${CMAKE_CURRENT_BINARY_DIR}/runs/${name})
    set_tests_properties("fuzz: ${name} for ${BRRDF_FUZZ_SECONDS} s from its seeds" PROPERTIES
      TIMEOUT 600 ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  else()
    target_sources(${target} PRIVATE replay_main.cpp)
    add_test(NAME "fuzz: ${name} replays its seed corpus" COMMAND ${target} ${corpus})
    set_tests_properties("fuzz: ${name} replays its seed corpus" PROPERTIES TIMEOUT 300)
  endif()
endfunction()

brrdf_fuzz_target(plan LIBS brrdf::daemon brrdf::acquisition brrdf::proto)
brrdf_fuzz_target(daemon_config LIBS brrdf::daemon)
brrdf_fuzz_target(hal_rig_config LIBS brrdf::hal)
brrdf_fuzz_target(sim_rig_config LIBS brrdf::sim_model)
brrdf_fuzz_target(material LIBS brrdf::sim_model)
brrdf_fuzz_target(varispec LIBS brrdf::hal)
brrdf_fuzz_target(fw102c LIBS brrdf::hal)
brrdf_fuzz_target(sim_ascii LIBS brrdf::sim_model)
brrdf_fuzz_target(sim_modbus LIBS brrdf::sim PkgConfig::FUZZ_MODBUS Threads::Threads)
brrdf_fuzz_target(session_file LIBS brrdf::store HDF5::HDF5)
brrdf_fuzz_target(gvcp LIBS brrdf::sim)
brrdf_fuzz_target(checkpoint LIBS brrdf::store brrdf::core)
