cmake_minimum_required(VERSION 3.25)
project(grainlab VERSION 0.1.0 LANGUAGES CXX)

# Release with -O3 unless the caller chose otherwise.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GRAINLAB_NATIVE "Compile for this machine's CPU (-march=native)" OFF)
option(GRAINLAB_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GRAINLAB_TESTS "Build the test suite" ON)
option(GRAINLAB_FUZZ "Build the libFuzzer targets in fuzz/ (clang; docs/fuzzing.md)" OFF)
option(GRAINLAB_BENCH "Build the Google Benchmark micro-benchmarks" ON)
# MPI (OpenMPI from Debian's packages) for sweeps spread over the ranks of `mpirun`: AUTO links it
# when it is installed, so a machine without it builds the same grainlab without (docs/mpi.md).
set(GRAINLAB_MPI "AUTO" CACHE STRING "Link MPI for distributed sweeps: AUTO (when found), ON or OFF")
set_property(CACHE GRAINLAB_MPI PROPERTY STRINGS AUTO ON OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(PNG REQUIRED)
# NLopt (libnlopt-cxx-dev, which brings libnlopt-dev): the calibration's derivative-free
# optimizers; nlopt.hpp wraps the C library, which either package's target links.
find_package(NLopt REQUIRED CONFIG)
if(TARGET NLopt::nlopt_cxx)
  set(GRAINLAB_NLOPT NLopt::nlopt_cxx)
else()
  set(GRAINLAB_NLOPT NLopt::nlopt)
endif()

add_compile_options(-Wall -Wextra -Wpedantic -Wno-unknown-pragmas)
# sqrt without errno: the same results, and loops over square roots can be vectorised (grainlab
# never reads errno after a math call).
add_compile_options(-fno-math-errno)
# No fused multiply-adds formed by the compiler (g++ contracts a * b + c by default, also in C++20
# mode): code compiled for a wider instruction set (the AVX-512 bond kernel, the native preset)
# then rounds as the generic build does, so that results are the same on every build.
add_compile_options(-ffp-contract=off)
if(GRAINLAB_NATIVE)
  add_compile_options(-march=native)
endif()
if(GRAINLAB_FUZZ)
  # Coverage for the fuzzer in every object, AddressSanitizer and UBSan everywhere; the targets
  # themselves link libFuzzer (fuzz/CMakeLists.txt).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GRAINLAB_SANITIZE)
  # gcc's 'undefined' leaves out float-cast-overflow (clang's, in the fuzz build, has it).
  add_compile_options(-fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer -fno-sanitize-recover=undefined,float-cast-overflow)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow)
endif()

# Version and git revision, baked into the binary and written into every summary.json.
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE GRAINLAB_GIT_REVISION
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT GRAINLAB_GIT_REVISION)
  set(GRAINLAB_GIT_REVISION "unknown")
endif()
configure_file(src/core/version.hpp.in ${CMAKE_BINARY_DIR}/generated/grainlab/version.hpp @ONLY)

file(GLOB_RECURSE GRAINLAB_LIB_SOURCES CONFIGURE_DEPENDS
  src/core/*.cpp src/model/*.cpp src/neighbor/*.cpp src/physics/*.cpp
  src/measure/*.cpp src/genesis/*.cpp src/io/*.cpp src/lab/*.cpp src/analysis/*.cpp src/report/*.cpp src/parallel/*.cpp)
add_library(grainlab_lib STATIC ${GRAINLAB_LIB_SOURCES})
target_include_directories(grainlab_lib PUBLIC ${CMAKE_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(grainlab_lib PUBLIC Eigen3::Eigen tomlplusplus::tomlplusplus fmt::fmt
  nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX PNG::PNG ${GRAINLAB_NLOPT})

file(GLOB GRAINLAB_APP_SOURCES CONFIGURE_DEPENDS src/app/*.cpp)
add_executable(grainlab ${GRAINLAB_APP_SOURCES})
target_link_libraries(grainlab PRIVATE grainlab_lib CLI11::CLI11)
if(NOT GRAINLAB_MPI STREQUAL "OFF")
  if(GRAINLAB_MPI STREQUAL "ON")
    find_package(MPI REQUIRED COMPONENTS CXX)
  else()
    find_package(MPI QUIET COMPONENTS CXX)
  endif()
  if(MPI_CXX_FOUND)
    # Only the executable's MPI session (src/app/mpi.cpp) sees MPI; the library stays free of it.
    target_link_libraries(grainlab PRIVATE MPI::MPI_CXX)
    target_compile_definitions(grainlab PRIVATE GRAINLAB_WITH_MPI=1)
    message(STATUS "grainlab: MPI ${MPI_CXX_VERSION} found: distributed sweeps under mpirun")
  else()
    message(STATUS "grainlab: MPI not found: built without it (install libopenmpi-dev for distributed sweeps)")
  endif()
endif()
set_target_properties(grainlab PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# The checkpoint fuzz seed's generator (docs/fuzzing.md), built only when asked for.
add_executable(grainlab_fuzz_seed EXCLUDE_FROM_ALL fuzz/make_checkpoint_seed.cpp)
target_link_libraries(grainlab_fuzz_seed PRIVATE grainlab_lib)
set_target_properties(grainlab_fuzz_seed PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

if(GRAINLAB_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRAINLAB_FUZZ)
  add_subdirectory(fuzz)
endif()
if(GRAINLAB_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found: bench/ micro-benchmarks are not built")
  endif()
endif()
