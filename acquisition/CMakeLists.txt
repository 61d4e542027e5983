# brrdf::acquisition — the one home of the science that runs a rig: plans (validate, expand,
# estimate on the rig-time model), the run engine and the adaptive strategies. brrdfd and
# brrdf-study both run it; it knows devices only through the HAL's interfaces and writes only
# through store/ — never the simulator, never gRPC.
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

file(GLOB acquisition_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(brrdf_acquisition STATIC ${acquisition_sources})
add_library(brrdf::acquisition ALIAS brrdf_acquisition)
target_include_directories(brrdf_acquisition PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_acquisition
  PUBLIC brrdf::core brrdf::hal brrdf::store brrdf::options
  PRIVATE spdlog::spdlog Threads::Threads brrdf::build_info)
brrdf_optimize(brrdf_acquisition)
