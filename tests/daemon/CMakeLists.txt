# test_daemon — the capture daemon: plans (pure), and brrdfd against brrdf-sim over the real
# protocols (sessions, lock, validation, watchers, data, faults, crash-resume, Python client).
find_package(OpenSSL REQUIRED)
file(GLOB daemon_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_daemon ${daemon_test_sources})
target_link_libraries(test_daemon PRIVATE brrdf::daemon brrdf::sim brrdf_study brrdf_catch_main brrdf::options OpenSSL::Crypto)
target_compile_definitions(test_daemon PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials"
  BRRDF_BRRDFD="$<TARGET_FILE:brrdfd>"
  BRRDF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BRRDF_PYTHON_STUBS="${PROJECT_BINARY_DIR}/proto/python"
  BRRDF_PYTHON_CLIENT="${PROJECT_SOURCE_DIR}/client/python/brrdf_capture.py"
  BRRDF_TEST_PYTHON="/usr/bin/python3")
add_dependencies(test_daemon brrdfd brrdf_python_stubs)
# Cases that serve a GigE camera hold the "gige" lock (one camera per address on a host).
catch_discover_tests(test_daemon TEST_SPEC "~[gige]~[.]" TEST_PREFIX "daemon: " PROPERTIES TIMEOUT 300)
catch_discover_tests(test_daemon TEST_SPEC "[gige]~[whole-plan]~[.]" TEST_PREFIX "daemon: " PROPERTIES TIMEOUT 300 RESOURCE_LOCK gige)
# Whole adaptive plans run twice (OURS against FULL, in-process against brrdfd): minutes in a
# Debug + ASan build, where Eigen runs unoptimized.
catch_discover_tests(test_daemon TEST_SPEC "[whole-plan]~[.]" TEST_PREFIX "daemon: " PROPERTIES TIMEOUT 1500 RESOURCE_LOCK gige)
