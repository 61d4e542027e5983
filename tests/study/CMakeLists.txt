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

# The evaluation's summary script against hand-made runs (no build needed).
add_test(NAME "study: evaluate_summary.py intervals, pairing and checks"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_evaluate_summary.py)

# The evaluation as CI runs it: a tuning material and a generated one over two noise seeds at a
# small size, every strategy, and its structural claims asserted (--check: disjoint sets, a row
# for every strategy of every task, finite figures, intervals). The published run is
# docs/study.md's command.
if(NOT BRRDF_SANITIZE)
  add_test(NAME "study: brrdf-study --evaluate small run, checked"
           COMMAND brrdf-study --evaluate --tuning-materials pink --evaluation-materials none --generated 1
                   --generated-seed 9001 --seeds 2 --width 40 --height 30 --no-plots --check
                   --out ${CMAKE_BINARY_DIR}/study-evaluate)
  set_tests_properties("study: brrdf-study --evaluate small run, checked" PROPERTIES TIMEOUT 900)
endif()
