# brrdf_sim_tests — the virtual rig: materials, image formation, clock, protocols byte for byte.
file(GLOB sim_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(brrdf_sim_tests ${sim_test_sources})
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
# brrdf::hal: test_inprocess_rig.cpp runs the same steps through the real drivers and in-process.
target_link_libraries(brrdf_sim_tests PRIVATE brrdf::sim brrdf::hal brrdf_catch_main brrdf::options
                      PkgConfig::MODBUS PkgConfig::ARAVIS)
target_compile_definitions(brrdf_sim_tests PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials")
# Tests that open a GigE camera on 127.0.0.1 hold the resource "gige": GVCP binds UDP 3956 on the
# address, so there is one camera per IP on a host and such tests must not run in parallel.
catch_discover_tests(brrdf_sim_tests TEST_SPEC "~[gige]~[.]" TEST_PREFIX "sim: " PROPERTIES TIMEOUT 300)
catch_discover_tests(brrdf_sim_tests TEST_SPEC "[gige]~[.]" TEST_PREFIX "sim: "
                     PROPERTIES TIMEOUT 300 RESOURCE_LOCK gige)
