# The rig-PC files of deploy/: the systemd units verify, the installed config parses, the
# completion completes. The package itself is built, installed and run by deploy/test-package.sh.
find_program(BRRDF_SYSTEMD_ANALYZE systemd-analyze)
if(BRRDF_SYSTEMD_ANALYZE)
  add_test(NAME "deploy: systemd-analyze verify passes on brrdfd.service and brrdf-sim.service"
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/verify_units.sh ${BRRDF_SYSTEMD_ANALYZE} ${PROJECT_SOURCE_DIR}/deploy/systemd
            $<TARGET_FILE:brrdfd> $<TARGET_FILE:brrdf-sim>)
endif()
add_test(NAME "deploy: the installed /etc/brrdf/brrdfd.toml parses, stores in /var/lib/brrdf and names rig.toml"
  COMMAND $<TARGET_FILE:brrdfd> --check-config --config ${PROJECT_BINARY_DIR}/deploy/etc/brrdfd.toml)
set_tests_properties("deploy: the installed /etc/brrdf/brrdfd.toml parses, stores in /var/lib/brrdf and names rig.toml"
  PROPERTIES PASS_REGULAR_EXPRESSION "rig config ${PROJECT_BINARY_DIR}/deploy/etc/rig.toml, storage /var/lib/brrdf/sessions")
add_test(NAME "deploy: bash completion of brrdfctl offers subcommands, options, strategies"
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_completion.sh ${PROJECT_SOURCE_DIR}/client/completion/brrdfctl.bash
          $<TARGET_FILE_DIR:brrdfctl>)
