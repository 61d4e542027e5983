# brrdf_client — what brrdfctl does, as a library (connection settings, commands, output,
# report folders, sphere renderings); brrdfctl — the command line on top. The tests link the
# library and run the binary.
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(OpenSSL REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(gRPC CONFIG REQUIRED)

file(GLOB client_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(brrdf_client STATIC ${client_sources})
add_library(brrdf::client ALIAS brrdf_client)
target_include_directories(brrdf_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(brrdf_client
  PUBLIC brrdf::core brrdf::store brrdf::sim brrdf::proto gRPC::grpc++ brrdf::options
  PRIVATE PNG::PNG tomlplusplus::tomlplusplus OpenSSL::Crypto OpenEXR::OpenEXR)
brrdf_optimize(brrdf_client)
# The report's figure script, for runs from the build tree (installed: share/brrdf/report_figures.py).
target_compile_definitions(brrdf_client PRIVATE
  BRRDF_REPORT_FIGURES_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/python/report_figures.py")

add_executable(brrdfctl app/main.cpp)
target_link_libraries(brrdfctl PRIVATE brrdf::client CLI11::CLI11 brrdf::options brrdf::build_info)
