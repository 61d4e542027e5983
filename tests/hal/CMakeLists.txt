# brrdf_hal_tests — every driver against the simulator over its real transport.
file(GLOB hal_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(brrdf_hal_tests ${hal_test_sources})
find_package(PkgConfig REQUIRED)
pkg_check_modules(HAL_TEST_MODBUS REQUIRED IMPORTED_TARGET libmodbus)
target_link_libraries(brrdf_hal_tests PRIVATE brrdf::hal brrdf::sim brrdf_catch_main brrdf::options
                      PkgConfig::HAL_TEST_MODBUS)
target_compile_definitions(brrdf_hal_tests PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials"
  BRRDF_TEST_PYTHON="/usr/bin/python3"
  BRRDF_TEST_TOOLS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
# As in tests/sim: cases that open a GigE camera hold the "gige" lock (one camera per address).
catch_discover_tests(brrdf_hal_tests TEST_SPEC "~[gige]~[usb]~[.]" TEST_PREFIX "hal: " PROPERTIES TIMEOUT 300)
catch_discover_tests(brrdf_hal_tests TEST_SPEC "[gige]~[usb]~[.]" TEST_PREFIX "hal: "
                     PROPERTIES TIMEOUT 300 RESOURCE_LOCK gige)
target_include_directories(brrdf_hal_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)

# The done-when of the hal issue, as a test: the probe tool lists all four simulated devices.
# It serves the simulator's default ports and the camera, so it holds both locks.
add_test(NAME "hal: brrdf-hal-probe lists the four simulated devices"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/probe_against_sim.sh $<TARGET_FILE:brrdf-sim>
                 $<TARGET_FILE:brrdf-hal-probe> ${PROJECT_SOURCE_DIR}/deploy/rig/sim.toml)
set_tests_properties("hal: brrdf-hal-probe lists the four simulated devices"
                     PROPERTIES TIMEOUT 120 RESOURCE_LOCK "gige;sim-default-ports")

# The usb:// transport for real: libftdi1/libusb against a fake FT232R in a umockdev testbed
# (test_usb_umockdev.cpp). It needs umockdev's LD_PRELOAD, so it runs as its own test under
# umockdev-wrapper; the discovered tests above exclude [usb].
pkg_check_modules(HAL_TEST_UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
target_link_libraries(brrdf_hal_tests PRIVATE PkgConfig::HAL_TEST_UMOCKDEV)
find_program(BRRDF_UMOCKDEV_WRAPPER umockdev-wrapper REQUIRED)
add_test(NAME "hal: USB under umockdev"
         COMMAND ${BRRDF_UMOCKDEV_WRAPPER} $<TARGET_FILE:brrdf_hal_tests> "[usb]")
set_tests_properties("hal: USB under umockdev" PROPERTIES TIMEOUT 120)
if(BRRDF_SANITIZE)
  # umockdev's preload library comes before the ASan runtime in the load order; ASan refuses
  # that by default. The order is harmless here (umockdev only wraps libc's I/O calls).
  set_tests_properties("hal: USB under umockdev" PROPERTIES
                       ENVIRONMENT "ASAN_OPTIONS=verify_asan_link_order=0:detect_leaks=0")
endif()
