# install.cmake — what `cmake --install` puts where, and the Debian package (CPack DEB) of it.
#   cmake --build build --target package      →  build/brrdf_<version>_amd64.deb
#   sudo apt install ./build/brrdf_<version>_amd64.deb
# Layout (docs/deploy.md): binaries in /usr/bin (brrdfd in /usr/sbin), configs in /etc/brrdf,
# data in /var/lib/brrdf, materials in /usr/share/brrdf, the Python client in python3's
# dist-packages, units and rules where systemd and udev look.
include(GNUInstallDirs)

install(TARGETS brrdfd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(TARGETS brrdfctl brrdf-sim brrdf-hal-probe RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# /etc/brrdf/brrdfd.toml: the desk config with the rig PC's paths (one source for [sensor] and
# [timing], which the campaign also copies from deploy/brrdfd-sim.toml).
file(READ ${PROJECT_SOURCE_DIR}/deploy/brrdfd-sim.toml brrdf_desk_config)
set(brrdf_installed_config "${brrdf_desk_config}")
string(REGEX REPLACE "^# brrdfd-sim.toml[^\n]*\n# A lab copies[^\n]*\n# with room[^\n]*\n"
  "# /etc/brrdf/brrdfd.toml — brrdfd on the rig PC (brrdfd.service). Shipped pointing at brrdf-sim's\n# devices (rig.toml beside it); a lab edits rig.toml for its devices and [storage] dir for a disk\n# with room for a night of frames (/usr/share/doc/brrdf/file-format.md gives the sizes).\n"
  brrdf_installed_config "${brrdf_installed_config}")
string(REPLACE "config = \"rig/sim.toml\"" "config = \"rig.toml\"  " brrdf_installed_config "${brrdf_installed_config}")
string(REGEX REPLACE "dir = \"~/.local/share/brrdf/sessions\"[^\n]*\n[^\n]*\n"
  "dir = \"/var/lib/brrdf/sessions\"   # one HDF5 file per session (brrdfd.service may write only\n                                   #   below /var/lib/brrdf: ReadWritePaths)\n"
  brrdf_installed_config "${brrdf_installed_config}")
if(brrdf_installed_config STREQUAL brrdf_desk_config OR NOT brrdf_installed_config MATCHES "/var/lib/brrdf/sessions"
   OR NOT brrdf_installed_config MATCHES "config = \"rig.toml\"")
  message(FATAL_ERROR "cmake/install.cmake: deploy/brrdfd-sim.toml changed shape; update the rewrite to /etc/brrdf/brrdfd.toml")
endif()
file(WRITE ${CMAKE_BINARY_DIR}/deploy/etc/brrdfd.toml "${brrdf_installed_config}")
configure_file(${PROJECT_SOURCE_DIR}/deploy/rig/sim.toml ${CMAKE_BINARY_DIR}/deploy/etc/rig.toml COPYONLY)
install(FILES ${CMAKE_BINARY_DIR}/deploy/etc/brrdfd.toml ${CMAKE_BINARY_DIR}/deploy/etc/rig.toml
        DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/brrdf)

install(DIRECTORY ${PROJECT_SOURCE_DIR}/simulator/materials/ DESTINATION ${CMAKE_INSTALL_DATADIR}/brrdf/materials
        FILES_MATCHING PATTERN "*.toml")
# brrdfctl report's figures: figures.json drawn with matplotlib (client/src/figure_set.hpp).
install(FILES ${PROJECT_SOURCE_DIR}/client/python/report_figures.py DESTINATION ${CMAKE_INSTALL_DATADIR}/brrdf)

# The Python client: the generated brrdf.v1 stubs as a package, and brrdf-capture.
install(DIRECTORY ${PROJECT_BINARY_DIR}/proto/python/brrdf DESTINATION lib/python3/dist-packages
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/client/python/brrdf_capture.py DESTINATION ${CMAKE_INSTALL_BINDIR}
        RENAME brrdf-capture)

# systemd, sysusers, tmpfiles, udev: Debian's fixed places (not under the prefix).
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/brrdfd.service ${PROJECT_SOURCE_DIR}/deploy/systemd/brrdf-sim.service
        DESTINATION lib/systemd/system)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/brrdf.sysusers DESTINATION lib/sysusers.d RENAME brrdf.conf)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/brrdf.tmpfiles DESTINATION lib/tmpfiles.d RENAME brrdf.conf)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/udev/60-brrdf.rules DESTINATION lib/udev/rules.d)
install(FILES ${PROJECT_SOURCE_DIR}/client/completion/brrdfctl.bash DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions
        RENAME brrdfctl)

# The docs, as the repository has them.
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} FILES_MATCHING PATTERN "*.md")

# Man pages from each binary's own --help and --version (help2man), so they never drift.
find_program(BRRDF_HELP2MAN help2man)
if(BRRDF_HELP2MAN)
  set(brrdf_man_pages)
  foreach(spec "brrdfd:8:the brrdf capture daemon" "brrdfctl:1:the brrdf command-line client"
               "brrdf-sim:1:the brrdf hardware simulator" "brrdf-hal-probe:1:check the devices a brrdf rig config names")
    string(REPLACE ":" ";" parts "${spec}")
    list(GET parts 0 tool)
    list(GET parts 1 section)
    list(GET parts 2 summary)
    set(page ${CMAKE_BINARY_DIR}/man/${tool}.${section})
    add_custom_command(OUTPUT ${page}.gz
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/man
      COMMAND ${BRRDF_HELP2MAN} --locale=C.UTF-8 --no-info --no-discard-stderr --section=${section}
              --name=${summary} --include=${PROJECT_SOURCE_DIR}/deploy/man/${tool}.h2m --output=${page} $<TARGET_FILE:${tool}>
      COMMAND gzip -9nf ${page}
      DEPENDS ${tool} ${PROJECT_SOURCE_DIR}/deploy/man/${tool}.h2m
      COMMENT "help2man ${tool}(${section})")
    list(APPEND brrdf_man_pages ${page}.gz)
    install(FILES ${page}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
  endforeach()
  add_custom_target(brrdf_man_pages ALL DEPENDS ${brrdf_man_pages})
else()
  message(STATUS "help2man not found: no man pages (deploy/install-deps.sh installs it)")
endif()

# --- the Debian package -------------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME brrdf)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "brrdf maintainers <brrdf@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "bispectral BRRDF acquisition: capture daemon, client, hardware simulator")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "brrdfd owns a bispectral BRRDF rig (Modbus turntable, tunable LCD filters, LED wheel,\nGenICam camera) and serves capture sessions and PCA-steered adaptive plans over gRPC;\nbrrdfctl and the Python module drive it; brrdf-sim simulates the rig on the real\nwire protocols. Results are HDF5 files.")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)  # dpkg-shlibdeps: every shared library the binaries link
set(CPACK_DEBIAN_PACKAGE_GENERATE_SHLIBS OFF)
# What dpkg-shlibdeps cannot see: sysusers/tmpfiles at install, the Python client's modules.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd, python3, python3-grpcio, python3-protobuf, python3-matplotlib")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3-h5py, hdf5-filter-plugin-blosc-serial, hdf5-tools")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles ${PROJECT_SOURCE_DIR}/deploy/debian/postinst
    ${PROJECT_SOURCE_DIR}/deploy/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
include(CPack)
