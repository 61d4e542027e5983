# brrdf::core — the science: spectra and colour, HDR merge, sphere geometry, Rusinkiewicz
# binning, the binned table, metrics. Eigen and the standard library only; no I/O.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_library(brrdf_core STATIC
  src/spectral.cpp
  src/band.cpp
  src/calibration.cpp
  src/colour.cpp
  src/cie_tables.cpp
  src/hdr.cpp
  src/metering.cpp
  src/rig_timing.cpp
  src/fresnel.cpp
  src/geometry.cpp
  src/turntable_check.cpp
  src/sphere_check.cpp
  src/rusinkiewicz.cpp
  src/table.cpp
  src/diffusion.cpp
  src/metrics.cpp
  src/pca.cpp
  src/pair_selection.cpp
  src/reconstruction.cpp
  src/render.cpp
  src/representation.cpp
  src/still_life.cpp
)
add_library(brrdf::core ALIAS brrdf_core)
target_include_directories(brrdf_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_core PUBLIC Eigen3::Eigen PRIVATE brrdf::options)
# The HDR merge and table accumulation are memory-bound inner loops; let them vectorize.
# -Wdouble-promotion here only: in the float hot loops a silent promotion halves the SIMD width.
target_compile_options(brrdf_core PRIVATE -Wdouble-promotion)
brrdf_optimize(brrdf_core)
# The turntable-angle fit is ~10⁸ small fixed-size Eigen products per angle: unoptimised (a
# sanitizer build) it is ~100× slower than at -O2, too slow for the daemon's own tests. Under the
# sanitizers it is still instrumented — only the optimizer stays on. The calibration's fit is
# the same kind of code: a few thousand evaluations of its 170-pair band model when it searches
# for the filters' side lobes (minutes at -O0).
if(BRRDF_SANITIZE)
  set_source_files_properties(src/turntable_check.cpp src/calibration.cpp PROPERTIES COMPILE_OPTIONS "-O2")
endif()
