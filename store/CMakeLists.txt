# brrdf::store — one capture session as one HDF5 file (SWMR journal, resume after a crash), and
# the calibration file sessions reference.
# FindHDF5 probes the HDF5 compiler wrapper with a C test program, so it needs C enabled.
enable_language(C)
# HL: the dimension-scale API (H5DS) the table's axes are attached with.
find_package(HDF5 REQUIRED COMPONENTS C HL)
# Visible everywhere: tests/store links it too (to inspect the filters of a written file).
set_target_properties(HDF5::HDF5 PROPERTIES IMPORTED_GLOBAL TRUE)

add_library(brrdf_store STATIC
  src/session_layout.cpp
  src/session_writer.cpp
  src/session_reader.cpp
  src/session_salvage.cpp
  src/calibration_file.cpp
  src/resume_checkpoint.cpp
)
add_library(brrdf::store ALIAS brrdf_store)
target_include_directories(brrdf_store PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# HDF5 stays an implementation detail: no HDF5 header appears in the public include dir.
find_package(ZLIB REQUIRED)  # the checkpoint's CRC-32
find_package(Threads REQUIRED)
target_link_libraries(brrdf_store PRIVATE HDF5::HDF5 ${HDF5_HL_LIBRARIES} ZLIB::ZLIB Threads::Threads brrdf::options)
brrdf_optimize(brrdf_store)
