# Tests mirror the tree: one Catch2 executable per module, each test case a ctest test.
find_package(Catch2 REQUIRED)
include(Catch)

# Catch2 v2's main() compiled once, shared by every suite (saves a slow TU per executable).
add_library(brrdf_catch_main STATIC support/catch_main.cpp)
target_link_libraries(brrdf_catch_main PUBLIC Catch2::Catch2)

# A fuzz build (BRRDF_FUZZ, clang) runs the fuzz targets only: the suites run in the g++ builds.
if(BRRDF_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(hal)
add_subdirectory(acquisition)
add_subdirectory(study)
add_subdirectory(proto)
add_subdirectory(daemon)
add_subdirectory(store)
add_subdirectory(client)
add_subdirectory(deploy)
add_subdirectory(fuzz)

# Every binary answers --version with the project's version and the commit it was built from.
foreach(binary brrdfd brrdfctl brrdf-sim brrdf-hal-probe brrdf-campaign brrdf-study)
  add_test(NAME "build: ${binary} --version names the version and the commit" COMMAND $<TARGET_FILE:${binary}> --version)
  set_tests_properties("build: ${binary} --version names the version and the commit" PROPERTIES
    PASS_REGULAR_EXPRESSION "^${binary} ${PROJECT_VERSION} \\(commit ([0-9a-f]+(-dirty)?|unknown)\\)")
endforeach()
# An unknown command is named, with and without global options before it (exit code 2: usage).
add_test(NAME "client: brrdfctl names an unknown command" COMMAND $<TARGET_FILE:brrdfctl> --server 127.0.0.1:1 bogus)
set_tests_properties("client: brrdfctl names an unknown command" PROPERTIES
  PASS_REGULAR_EXPRESSION "brrdfctl: unknown command 'bogus'")
