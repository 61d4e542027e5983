# brrdf_acquisition_tests — plans (validation, expansion, estimate) and the one rig-time model
# against the simulator's clock.
file(GLOB acquisition_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(brrdf_acquisition_tests ${acquisition_test_sources})
target_link_libraries(brrdf_acquisition_tests PRIVATE brrdf::acquisition brrdf::sim brrdf_catch_main brrdf::options)
catch_discover_tests(brrdf_acquisition_tests TEST_PREFIX "acquisition: " PROPERTIES TIMEOUT 300)
