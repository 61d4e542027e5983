# test_client — brrdfctl: the library's pure parts (settings, output, report, render) in
# Catch2, and every command of the binary against brrdf-sim + brrdfd (Python, tests/client/*.py).
file(GLOB client_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_client ${client_test_sources})
find_package(OpenEXR CONFIG REQUIRED)
target_link_libraries(test_client PRIVATE brrdf::client brrdf::sim brrdf::store brrdf_catch_main brrdf::options OpenEXR::OpenEXR)
target_compile_definitions(test_client PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials"
  BRRDF_BRRDFCTL="$<TARGET_FILE:brrdfctl>")
add_dependencies(test_client brrdfctl)
catch_discover_tests(test_client TEST_PREFIX "client: " PROPERTIES TIMEOUT 300)

# brrdfctl end to end (test_brrdfctl.py): the real binary against a real brrdf-sim + brrdfd, one
# ctest per test class. Each class serves the simulator's GigE camera on 127.0.0.1: one at a time.
add_dependencies(test_client brrdfd brrdf-sim brrdf_python_stubs)
foreach(brrdfctl_test_class TestCommands TestSessionControl TestAuth TestReconnect)
  add_test(NAME "client: brrdfctl ${brrdfctl_test_class}"
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_brrdfctl.py ${brrdfctl_test_class})
  set_tests_properties("client: brrdfctl ${brrdfctl_test_class}" PROPERTIES
    RESOURCE_LOCK gige
    TIMEOUT 600
    ENVIRONMENT "BRRDFCTL=$<TARGET_FILE:brrdfctl>;BRRDFD=$<TARGET_FILE:brrdfd>;BRRDF_SIM=$<TARGET_FILE:brrdf-sim>;BRRDF_MATERIALS_DIR=${PROJECT_SOURCE_DIR}/simulator/materials;BRRDF_PYTHON_STUBS=${PROJECT_BINARY_DIR}/proto/python")
endforeach()

# docs/file-format.md's numpy recipe against a material's truth: a session file whose table is
# the exact truth at every bin centre, then the recipe run from the docs on it.
add_executable(brrdf_write_truth_session write_truth_session.cpp)
target_link_libraries(brrdf_write_truth_session PRIVATE brrdf::sim brrdf::store brrdf::options)
target_compile_definitions(brrdf_write_truth_session PRIVATE
  BRRDF_MATERIALS_DIR="${PROJECT_SOURCE_DIR}/simulator/materials")
set(truth_session ${CMAKE_CURRENT_BINARY_DIR}/truth_fluorescent_orange.h5)
set(truth_json ${CMAKE_CURRENT_BINARY_DIR}/truth_fluorescent_orange.json)
add_test(NAME "client: write a truth session for the numpy recipe"
         COMMAND brrdf_write_truth_session fluorescent-orange ${truth_session} ${truth_json})
set_tests_properties("client: write a truth session for the numpy recipe" PROPERTIES FIXTURES_SETUP numpy_recipe)
add_test(NAME "client: the numpy recipe of docs/file-format.md reads the truth back"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_numpy_recipe.py
                 ${PROJECT_SOURCE_DIR}/docs/file-format.md ${truth_session} ${truth_json})
set_tests_properties("client: the numpy recipe of docs/file-format.md reads the truth back" PROPERTIES
  FIXTURES_REQUIRED numpy_recipe)

# docs/render.md's numpy loader of the bispectral table export, run as written on brrdfctl's exports.
add_test(NAME "client: the table export's numpy loader of docs/render.md"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_table_export.py
                 ${PROJECT_SOURCE_DIR}/docs/render.md $<TARGET_FILE:brrdfctl> ${CMAKE_CURRENT_BINARY_DIR}/table_export)
set_tests_properties("client: the table export's numpy loader of docs/render.md" PROPERTIES
  ENVIRONMENT "BRRDF_MATERIALS_DIR=${PROJECT_SOURCE_DIR}/simulator/materials")

# The report page in a real browser: figures drawn (PNG, PDF, SVG), colour ranges set by what is
# shown, and headless Chromium loading index.html with every image decoded and no console error.
# Release build only: under the sanitizers the report's code runs in test_report.cpp already, and
# a 170-pair report at -O0 would only add minutes to CI.
if(NOT BRRDF_SANITIZE)
add_test(NAME "client: the report page loads in headless Chromium"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_report_page.py $<TARGET_FILE:brrdfctl>
                 $<TARGET_FILE:brrdf_write_truth_session> ${CMAKE_CURRENT_BINARY_DIR}/report_page)
set_tests_properties("client: the report page loads in headless Chromium" PROPERTIES
  TIMEOUT 600 ENVIRONMENT "BRRDF_MATERIALS_DIR=${PROJECT_SOURCE_DIR}/simulator/materials")
endif()
