# brrdf::hal — device interfaces, drivers (Modbus turntable, VariSpec filter, FW102C wheel,
# Aravis camera), byte-stream transports and device URIs. No gRPC, no HDF5.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HAL_MODBUS REQUIRED IMPORTED_TARGET libmodbus)
pkg_check_modules(HAL_ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(HAL_FTDI REQUIRED IMPORTED_TARGET libftdi1)
pkg_check_modules(HAL_USB REQUIRED IMPORTED_TARGET libusb-1.0)
find_package(spdlog REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Threads REQUIRED)

# brrdf::hal_interfaces — the device interfaces without any driver: devices.hpp, result.hpp and
# the RigConfig value types of rig_config.hpp, usable header-only (the config's TOML reader, the
# drivers and Rig are brrdf::hal's compiled code). What a device implementation outside the HAL
# (the simulator's in-process rig) builds against, without libmodbus, Aravis or libusb. Also the
# header-only strict TOML reader (strict_toml.hpp) that every config and material reader uses.
add_library(brrdf_hal_interfaces INTERFACE)
add_library(brrdf::hal_interfaces ALIAS brrdf_hal_interfaces)
target_include_directories(brrdf_hal_interfaces INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_hal_interfaces INTERFACE tomlplusplus::tomlplusplus)

file(GLOB hal_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(brrdf_hal STATIC ${hal_sources})
add_library(brrdf::hal ALIAS brrdf_hal)
target_link_libraries(brrdf_hal
  PUBLIC brrdf::hal_interfaces Threads::Threads
  PRIVATE PkgConfig::HAL_MODBUS PkgConfig::HAL_ARAVIS PkgConfig::HAL_FTDI PkgConfig::HAL_USB
          spdlog::spdlog tomlplusplus::tomlplusplus brrdf::options)

# brrdf-hal-probe RIG.toml — what each configured device says it is, and whether it answers.
add_executable(brrdf-hal-probe app/probe.cpp)
target_link_libraries(brrdf-hal-probe PRIVATE brrdf::hal brrdf::options brrdf::build_info)
