cmake_minimum_required(VERSION 3.25)
project(handlab VERSION 0.1.0 LANGUAGES CXX)

option(HANDLAB_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(HANDLAB_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HANDLAB_TESTS "Build the tests" ON)
option(HANDLAB_BENCH "Build the benchmarks" ON)
option(HANDLAB_TSAN "Build with ThreadSanitizer" OFF)
option(HANDLAB_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; with ASan + UBSan)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Results are the same bits on every x86-64 machine running a build: the compiler fuses no
# multiply-add on its own (see also analysis/numerics.h).
add_compile_options(-ffp-contract=off)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenSSL REQUIRED)  # libcrypto: SHA-256 of access tokens and of job inputs
find_package(ZLIB REQUIRED)     # gzip-compressed recordings
find_package(libxdf REQUIRED)   # XDF recordings (LabRecorder), read through Debian's libxdf
find_package(pugixml REQUIRED)  # its XML: libxdf's own parser, also for our check of the headers
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
# Debian's cpp-httplib is a compiled library; its .pc file carries the OpenSSL/zlib/Brotli defines
# the library was built with, which our translation units must match.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)  # PostgreSQL study databases
pkg_check_modules(RSVG REQUIRED IMPORTED_TARGET librsvg-2.0 cairo)  # figures: SVG → PNG, PDF
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)     # a Liberty on USB

# Warnings: an INTERFACE target linked PRIVATE by every target of ours.
add_library(handlab_warnings INTERFACE)
target_compile_options(handlab_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wconversion-null $<$<BOOL:${HANDLAB_WERROR}>:-Werror>)
# GCC 12 at -O2/-O3 reports bogus -Wrestrict overlaps inside libstdc++'s string concatenation
# (GCC bug 105329); the warning stays on for other compilers and versions.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(handlab_warnings INTERFACE -Wno-restrict)
endif()

if(HANDLAB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
  # GCC's flow analysis under the sanitizers flags libstdc++'s own std::regex (used by valijson)
  # as maybe-uninitialized (GCC bug 105562); the Release build keeps the warning.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(handlab_warnings INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()

if(HANDLAB_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")  # as for ASan above (GCC bug 105562)
    target_compile_options(handlab_warnings INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()

if(HANDLAB_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "HANDLAB_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# The build id stamped into the binary and into every result.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE HANDLAB_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT HANDLAB_GIT_COMMIT)
  set(HANDLAB_GIT_COMMIT "unknown")
endif()

add_subdirectory(analysis)
add_subdirectory(storage)
add_subdirectory(api)
add_subdirectory(server)

if(HANDLAB_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HANDLAB_BENCH)
  add_subdirectory(bench)
endif()
if(HANDLAB_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
