# brrdf_proto_tests — the brrdf.v1 API as generated: services and methods, wire round trips.
file(GLOB proto_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(brrdf_proto_tests ${proto_test_sources})
target_link_libraries(brrdf_proto_tests PRIVATE brrdf::proto brrdf_catch_main brrdf::options)
catch_discover_tests(brrdf_proto_tests TEST_PREFIX "proto: " PROPERTIES TIMEOUT 120)
add_test(NAME "proto: Python stubs generate and import"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/python_stubs.sh ${PROJECT_SOURCE_DIR}/proto
                 ${CMAKE_CURRENT_BINARY_DIR}/python)
