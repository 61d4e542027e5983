# brrdf-demo — the core pipeline end to end on a synthetic sphere (the README's first command
# until the daemon lands). Writes PNGs through the client's one writer (image_files.hpp).
add_executable(brrdf-demo demo.cpp)
target_link_libraries(brrdf-demo PRIVATE brrdf::core brrdf::client brrdf::options)
