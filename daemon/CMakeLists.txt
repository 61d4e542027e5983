# brrdf_daemon — the capture daemon's library (plans, run engine, sessions, gRPC services) and
# brrdfd, the daemon itself. The tests link the library.
find_package(spdlog REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(Threads REQUIRED)
find_package(gRPC CONFIG REQUIRED)

add_library(brrdf_daemon STATIC
  src/config.cpp src/rig_lock.cpp src/rig_host.cpp
  src/session_manager.cpp src/calibrations.cpp src/digest.cpp src/convert.cpp src/services.cpp src/auth.cpp)
add_library(brrdf::daemon ALIAS brrdf_daemon)
target_include_directories(brrdf_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_daemon
  PUBLIC brrdf::acquisition brrdf::core brrdf::hal brrdf::store brrdf::proto gRPC::grpc++_reflection brrdf::options
  PRIVATE spdlog::spdlog tomlplusplus::tomlplusplus OpenSSL::Crypto Threads::Threads)
target_compile_definitions(brrdf_daemon PRIVATE BRRDF_VERSION="${PROJECT_VERSION}")
# The source commit every session file records (software_commit), regenerated at each build.
set(brrdf_build_info ${CMAKE_CURRENT_BINARY_DIR}/generated/brrdf_build_info.hpp)
add_custom_target(brrdf_build_info
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${brrdf_build_info} -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${brrdf_build_info}
  COMMENT "brrdf: source commit")
add_dependencies(brrdf_daemon brrdf_build_info)
target_include_directories(brrdf_daemon PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
brrdf_optimize(brrdf_daemon)

add_executable(brrdfd app/main.cpp)
target_link_libraries(brrdfd PRIVATE brrdf::daemon spdlog::spdlog CLI11::CLI11 brrdf::options)
