# Tests mirror the tree: one Catch2 executable per module, each test case a ctest test.
find_package(Catch2 REQUIRED)
include(Catch)

# Catch2 v2's main() compiled once, shared by every suite (saves a slow TU per executable).
add_library(brrdf_catch_main STATIC support/catch_main.cpp)
target_link_libraries(brrdf_catch_main PUBLIC Catch2::Catch2)

add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(hal)
add_subdirectory(acquisition)
add_subdirectory(study)
add_subdirectory(proto)
add_subdirectory(daemon)
add_subdirectory(store)
add_subdirectory(client)
