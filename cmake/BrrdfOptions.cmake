# Shared compile settings for our own code: one INTERFACE target every brrdf target links PRIVATE.
# Warnings are errors here only, never on third-party headers (those come in as SYSTEM).
add_library(brrdf_options INTERFACE)
add_library(brrdf::options ALIAS brrdf_options)
target_compile_options(brrdf_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  -Wformat=2 -Wimplicit-fallthrough)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # The warning gate is g++'s (every build but the clang fuzz build).
  # GCC 12 raises false -Wrestrict errors inside libstdc++'s std::string at -O3 (GCC PR105329).
  target_compile_options(brrdf_options INTERFACE -Werror -Wno-restrict)
endif()

option(BRRDF_FUZZ "Build the libFuzzer targets of tests/fuzz (clang): every library instrumented for coverage, ASan + UBSan" OFF)
if(BRRDF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BRRDF_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
  endif()
  target_compile_options(brrdf_options INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(brrdf_options INTERFACE -fsanitize=address,undefined)
endif()

if(BRRDF_SANITIZE)
  # ASan + UBSan; UBSan findings abort so ctest sees them as failures.
  target_compile_options(brrdf_options INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(brrdf_options INTERFACE -fsanitize=address,undefined)
endif()

# Hot loops (HDR merge, table scatter, frame rendering) are built -O3 in every build type, so a
# RelWithDebInfo build is what the benchmarks measure — except under the sanitizers, where -O3
# adds nothing and makes GCC 12 raise false -Wstringop-overflow errors in fmt.
function(brrdf_optimize target)
  if(NOT BRRDF_SANITIZE AND NOT BRRDF_FUZZ)
    target_compile_options(${target} PRIVATE -O3)
  endif()
endfunction()
