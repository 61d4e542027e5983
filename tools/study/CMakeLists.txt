# brrdf-study — the PCA study (docs/study.md): the simulator's image formation through HDR merge,
# PCA, pair selection and reconstruction, scored against ground truth, rig time on the
# simulator's clock; CSV + PNG charts (plot_study.py, matplotlib) into a report folder.
# The study library is the executable's own code, split out so tests/study can drive it.
add_library(brrdf_study STATIC study_rig.cpp strategies.cpp inprocess_capture.cpp calibration_check.cpp angle_check.cpp)
target_include_directories(brrdf_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(brrdf_study PUBLIC brrdf::acquisition brrdf::sim_model brrdf::hal brrdf::store brrdf::core PRIVATE brrdf::options)
brrdf_optimize(brrdf_study)

find_package(CLI11 REQUIRED)
add_executable(brrdf-study main.cpp evaluation.cpp)
target_link_libraries(brrdf-study PRIVATE brrdf_study CLI11::CLI11 brrdf::options brrdf::build_info)
target_compile_definitions(brrdf-study PRIVATE
  BRRDF_STUDY_PLOT_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/plot_study.py"
  BRRDF_STUDY_EVALUATE_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/evaluate_summary.py")
brrdf_optimize(brrdf-study)
