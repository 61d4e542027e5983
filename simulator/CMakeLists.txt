# The virtual rig, in two libraries:
#   brrdf::sim_model — materials, image formation, ground truth, the rig clock, the device models
#     (turntable, VariSpec, FW102C), the rig config, the rig-time model and the in-process rig
#     (inprocess_rig.hpp: the models behind the HAL's device interfaces). No libmodbus, no Aravis,
#     no sockets: studies and tests run the acquisition engine on it in-process.
#   brrdf::sim — the same models served over the real protocols (Modbus TCP/RTU, VariSpec/FW102C
#     ASCII, GigE Vision) and assembled as SimRig.
# brrdf-sim — the process that serves them all on 127.0.0.1 (and ptys).
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
find_package(tomlplusplus REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)

# The servers and what assembles them; every other source is the model.
set(sim_server_sources
  ${CMAKE_CURRENT_SOURCE_DIR}/src/ascii_server.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/gige_camera.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/gvcp.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/modbus_server.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/rig.cpp)
file(GLOB sim_model_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(REMOVE_ITEM sim_model_sources ${sim_server_sources})

add_library(brrdf_sim_model STATIC ${sim_model_sources})
add_library(brrdf::sim_model ALIAS brrdf_sim_model)
target_include_directories(brrdf_sim_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_sim_model
  PUBLIC brrdf::core brrdf::hal_interfaces Threads::Threads
  PRIVATE tomlplusplus::tomlplusplus brrdf::options)
brrdf_optimize(brrdf_sim_model)
# A scattering-medium material solves its radiative transfer once when it loads (Nyström LU per
# albedo node, an SVD to compress its lobes): a second at -O2, half a minute at the sanitizers'
# -O0, paid by every test process that loads one. Those two files are built -O2 in every build
# type (still instrumented under the sanitizers).
if(BRRDF_SANITIZE OR BRRDF_FUZZ)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/radiative_transfer.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/material.cpp
                              PROPERTIES COMPILE_OPTIONS "-O2")
endif()
# Where the shipped material library lives, for `--material <name>` lookups from the build tree.
target_compile_definitions(brrdf_sim_model PRIVATE
  BRRDF_MATERIALS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/materials")

add_library(brrdf_sim STATIC ${sim_server_sources})
add_library(brrdf::sim ALIAS brrdf_sim)
target_include_directories(brrdf_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_sim
  PUBLIC brrdf::sim_model Threads::Threads
  PRIVATE PkgConfig::MODBUS PkgConfig::ARAVIS spdlog::spdlog brrdf::options util)
brrdf_optimize(brrdf_sim)
# The camera's GenICam file (simulator/data/brrdf-sim-camera.xml), found from the build tree.
target_compile_definitions(brrdf_sim PRIVATE
  BRRDF_SIM_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

add_executable(brrdf-sim app/main.cpp)
find_package(CLI11 REQUIRED)
target_link_libraries(brrdf-sim PRIVATE brrdf::sim spdlog::spdlog CLI11::CLI11 brrdf::options brrdf::build_info)
