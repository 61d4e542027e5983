# test_client — brrdfctl: the library's pure parts (settings, output, report, render) in
# Catch2, and every command of the binary against brrdf-sim + brrdfd (Python, tests/client/*.py).
file(GLOB client_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_client ${client_test_sources})
target_link_libraries(test_client PRIVATE brrdf::client brrdf::sim brrdf::store brrdf_catch_main brrdf::options)
target_compile_definitions(test_client PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials"
  BRRDF_BRRDFCTL="$<TARGET_FILE:brrdfctl>")
add_dependencies(test_client brrdfctl)
catch_discover_tests(test_client TEST_PREFIX "client: " PROPERTIES TIMEOUT 300)
