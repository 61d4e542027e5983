# brrdf-demo — the core pipeline end to end on a synthetic sphere (the README's first command
# until the daemon lands). Writes PNGs through libpng.
find_package(PNG REQUIRED)
add_executable(brrdf-demo demo.cpp)
target_link_libraries(brrdf-demo PRIVATE brrdf::core PNG::PNG brrdf::options)
