# brrdf_daemon — the capture daemon's library (plans, run engine, sessions, gRPC services) and
# brrdfd, the daemon itself. The tests link the library.
find_package(spdlog REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)  # sd_notify, sd_journal_send

add_library(brrdf_daemon STATIC
  src/config.cpp src/rig_lock.cpp src/rig_host.cpp
  src/session_manager.cpp src/calibrations.cpp src/digest.cpp src/convert.cpp src/services.cpp src/auth.cpp
  src/service_manager.cpp src/roles.cpp src/tokens.cpp src/client_limits.cpp src/parse_errors.cpp)
add_library(brrdf::daemon ALIAS brrdf_daemon)
target_include_directories(brrdf_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_daemon
  PUBLIC brrdf::acquisition brrdf::core brrdf::hal brrdf::store brrdf::proto gRPC::grpc++_reflection brrdf::options
  PRIVATE spdlog::spdlog tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads brrdf::build_info PkgConfig::SYSTEMD)
brrdf_optimize(brrdf_daemon)

add_executable(brrdfd app/main.cpp)
target_link_libraries(brrdfd PRIVATE brrdf::daemon spdlog::spdlog CLI11::CLI11 brrdf::options brrdf::build_info)
