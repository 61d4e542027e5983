# brrdf_study_tests — the study's pipeline: calibration against the simulator's truth, metered
# capture, held-out reconstruction against a noise-derived floor, the plans' rig time.
file(GLOB study_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(brrdf_study_tests ${study_test_sources})
target_link_libraries(brrdf_study_tests PRIVATE brrdf_study brrdf_catch_main brrdf::options)
target_compile_definitions(brrdf_study_tests PRIVATE BRRDF_REPO_DIR="${PROJECT_SOURCE_DIR}")
# The in-process engine runs whole plans ([engine]): too long for a Debug + ASan build, where the
# daemon suite's in-process identity case covers the same code. A TEST_SPEC with only negations
# would also list Catch's hidden tests ([.figures]: runs for docs' figures, minutes each), so
# every spec here and in the other test folders excludes [.] explicitly.
if(BRRDF_SANITIZE)
  catch_discover_tests(brrdf_study_tests TEST_SPEC "~[engine]~[.]" TEST_PREFIX "study: " PROPERTIES TIMEOUT 600)
else()
  catch_discover_tests(brrdf_study_tests TEST_PREFIX "study: " PROPERTIES TIMEOUT 600)
endif()

# The default study run, as CI runs it (the --full run makes docs/study.md's figures). Not
# under the sanitizers: it is a long numerical run, and the suite above covers its code there.
if(NOT BRRDF_SANITIZE)
  add_test(NAME "study: brrdf-study default run"
           COMMAND brrdf-study --out ${CMAKE_BINARY_DIR}/study-default)
  set_tests_properties("study: brrdf-study default run" PROPERTIES TIMEOUT 1800)
endif()
