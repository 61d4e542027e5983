# brrdf — bispectral BRRDF acquisition: top-level build.
cmake_minimum_required(VERSION 3.25)
project(brrdf VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(BRRDF_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BRRDF_BUILD_TESTS "Build the Catch2 test suites" ON)
option(BRRDF_BUILD_BENCH "Build the Google Benchmark binaries" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(cmake/BrrdfOptions.cmake)
# An installed brrdf is a system service (units, /etc/brrdf, /var/lib/brrdf): /usr unless told.
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX /usr CACHE PATH "Install prefix" FORCE)
endif()

# brrdf::build_info — the version and the source commit (regenerated at every build, rewritten
# only when they change: cmake/build_info.cmake) that every binary answers --version with and
# every session file records.
set(BRRDF_BUILD_INFO_HEADER ${CMAKE_BINARY_DIR}/generated/brrdf_build_info.hpp)
add_custom_target(brrdf_build_info_header
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${BRRDF_BUILD_INFO_HEADER} -DVERSION=${PROJECT_VERSION}
          -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${BRRDF_BUILD_INFO_HEADER}
  COMMENT "brrdf: version and source commit")
add_library(brrdf_build_info INTERFACE)
add_library(brrdf::build_info ALIAS brrdf_build_info)
target_include_directories(brrdf_build_info INTERFACE ${CMAKE_BINARY_DIR}/generated)
add_dependencies(brrdf_build_info brrdf_build_info_header)

add_subdirectory(core)
add_subdirectory(store)
add_subdirectory(simulator)
add_subdirectory(hal)
add_subdirectory(acquisition)
add_subdirectory(proto)
add_subdirectory(daemon)
add_subdirectory(client)
add_subdirectory(tools/demo)
add_subdirectory(tools/study)
add_subdirectory(tools/campaign)
include(cmake/install.cmake)
if(BRRDF_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(BRRDF_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
