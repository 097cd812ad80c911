cmake_minimum_required(VERSION 3.25)
project(apb LANGUAGES C CXX VERSION 0.1.0)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(APB_NATIVE "Compile for the host CPU (-march=native)" ON)
# The GEMM kernels are chosen at compile time for the CPU the build targets (docs/conventions.md):
# `avx2` keeps -march=native but turns AVX-512 off, so that an AVX-512 machine builds, tests and
# benchmarks what an AVX2-only CPU runs.
set(APB_ISA "native" CACHE STRING "SIMD level on top of -march=native: native or avx2")
set_property(CACHE APB_ISA PROPERTY STRINGS native avx2)
option(APB_BUILD_TESTS "Build the GoogleTest suite" ON)
option(APB_BUILD_BENCH "Build the Google Benchmark programs" ON)

# designated initializers that leave defaulted members out are intended, hence no
# -Wmissing-field-initializers
add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers)
if(APB_NATIVE)
  add_compile_options(-march=native)
endif()
if(APB_ISA STREQUAL "avx2")
  add_compile_options(-mavx2 -mfma -mno-avx512f)
elseif(NOT APB_ISA STREQUAL "native")
  message(FATAL_ERROR "APB_ISA must be native or avx2, not '${APB_ISA}'")
endif()
# GCC 12 reports false -Wmaybe-uninitialized inside its own AVX-512 headers (GCC bug 105593)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-maybe-uninitialized)
endif()
# Release: -O3 without -ffast-math (results must be bit-reproducible and NaN checks must work).
# -fno-math-errno changes no result: it only drops the errno branch that keeps sqrt loops
# (Adam) from vectorising.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
add_compile_options(-fno-math-errno)
# Eigen puts GEMM packing blocks on the stack up to this size and heap-allocates above it; the
# 256 x 256 float blocks of nn::Gemm's serial tiles (256 KiB) need more than the 128 KiB default.
# Every thread's stack (8 MiB main, 4 MiB oneTBB workers) has room for it.
add_compile_definitions(EIGEN_STACK_ALLOCATION_LIMIT=524288)

# ---- dependencies (Debian packages only; scripts/setup installs them) ----
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(spdlog REQUIRED)
# MPI (Debian's OpenMPI) runs meta-training over several processes; optional.
find_package(MPI COMPONENTS CXX QUIET)
option(APB_WITH_MPI "Build the multi-process runner (needs MPI)" ${MPI_CXX_FOUND})
if(APB_WITH_MPI AND NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "APB_WITH_MPI is on but no MPI was found (scripts/setup installs OpenMPI)")
endif()
# Debian's mujocoConfig.cmake names a non-existent qhull include folder, so locate MuJoCo directly.
find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
find_library(MUJOCO_LIBRARY mujoco REQUIRED)
add_library(apb_mujoco INTERFACE)
target_include_directories(apb_mujoco SYSTEM INTERFACE ${MUJOCO_INCLUDE_DIR})
target_link_libraries(apb_mujoco INTERFACE ${MUJOCO_LIBRARY})

# Where the tool and the tests find data/models and data/presets at run time.
set(APB_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# ---- libraries and the tool ----
add_subdirectory(src/common)
add_subdirectory(src/sim)
foreach(dir src/dist src/nn src/rl src/theory src/storage)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
add_subdirectory(src/tool)

if(APB_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(APB_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
