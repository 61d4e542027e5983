# brrdf_store_tests — the session file: round trips, SWMR reading, crash and resume, h5py; the
# calibration file.
add_executable(brrdf_store_tests test_session_file.cpp test_session_format.cpp test_calibration_file.cpp)
target_compile_definitions(brrdf_store_tests PRIVATE
  BRRDF_STORE_FORMAT1_FIXTURE="${CMAKE_CURRENT_SOURCE_DIR}/data/format1_session.h5.gz")
# HDF5::HDF5 (made global by store/) directly too: the tests inspect the dataset creation properties (Fletcher32, deflate).
find_package(Threads REQUIRED)
target_link_libraries(brrdf_store_tests PRIVATE brrdf::store brrdf::core HDF5::HDF5 ${HDF5_HL_LIBRARIES} Threads::Threads brrdf_catch_main
                                                brrdf::options)
# Debian's libblosc keeps a few KiB it never frees, and HDF5 unloads the plugin at exit, so
# LeakSanitizer reports them from an "<unknown module>" no suppression can name: the cases that
# load blosc run without leak detection under the sanitizers (ASan's other checks stay on).
set(store_blosc_env "")
if(BRRDF_SANITIZE)
  set(store_blosc_env ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
endif()
catch_discover_tests(brrdf_store_tests TEST_SPEC "~[blosc]~[.]" TEST_PREFIX "store: " PROPERTIES TIMEOUT 300)
catch_discover_tests(brrdf_store_tests TEST_SPEC "[blosc]~[.]" TEST_PREFIX "store: " PROPERTIES TIMEOUT 300 ${store_blosc_env})

# A file written by the library, opened by h5py (what a user without our code has).
add_executable(brrdf_store_write_sample write_sample.cpp)
target_link_libraries(brrdf_store_write_sample PRIVATE brrdf::store brrdf::options)
set(store_sample_file ${CMAKE_CURRENT_BINARY_DIR}/h5py_sample.h5)
add_test(NAME "store: write a sample session for h5py"
         COMMAND brrdf_store_write_sample ${store_sample_file})
set_tests_properties("store: write a sample session for h5py" PROPERTIES FIXTURES_SETUP store_h5py_sample)
add_test(NAME "store: h5py reads the session file"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_h5py.py ${store_sample_file})
set_tests_properties("store: h5py reads the session file" PROPERTIES FIXTURES_REQUIRED store_h5py_sample)

# The same with blosc frames: h5py (and h5dump) find Debian's blosc plugin without HDF5_PLUGIN_PATH.
set(store_blosc_sample_file ${CMAKE_CURRENT_BINARY_DIR}/h5py_sample_blosc.h5)
add_test(NAME "store: write a blosc sample session for h5py"
         COMMAND brrdf_store_write_sample ${store_blosc_sample_file} blosc)
set_tests_properties("store: write a blosc sample session for h5py" PROPERTIES FIXTURES_SETUP store_h5py_blosc_sample
                     ${store_blosc_env})
add_test(NAME "store: h5py reads the blosc session file"
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_h5py.py ${store_blosc_sample_file} blosc)
set_tests_properties("store: h5py reads the blosc session file" PROPERTIES FIXTURES_REQUIRED store_h5py_blosc_sample
                     ENVIRONMENT_MODIFICATION "HDF5_PLUGIN_PATH=unset:")
