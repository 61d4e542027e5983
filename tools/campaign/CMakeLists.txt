# brrdf-campaign — the scoring half of deploy/run-campaign.sh (docs/campaign.md): checks a
# campaign's material and simulator rig config before anything starts, and scores session files
# against the simulator's ground truth (D65 renderings: rest / highlight PSNR, ΔE00; relative
# RMSE of the reconstructed bins), the per-pair scale fitted on the measured bins.
find_package(CLI11 REQUIRED)
add_executable(brrdf-campaign main.cpp)
target_link_libraries(brrdf-campaign PRIVATE brrdf::store brrdf::sim_model brrdf::core CLI11::CLI11 brrdf::options brrdf::build_info)
brrdf_optimize(brrdf-campaign)
