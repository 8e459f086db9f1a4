cmake_minimum_required(VERSION 3.20)
project(radixk VERSION 0.1.0 LANGUAGES CXX)

# ---- options ---------------------------------------------------------------
option(RADIXK_BUILD_TESTS "Build the tests" ON)
option(RADIXK_BUILD_BENCH "Build the Google Benchmark kernels" ON)
option(RADIXK_BUILD_MPI "Build the MPI parts against the system MPI (Open MPI)" ON)
option(RADIXK_BUILD_SMPI "Build the MPI parts against SimGrid SMPI" ON)
option(RADIXK_BUILD_FUZZ "Build the libFuzzer targets (needs clang++)" ON)
set(RADIXK_SANITIZE "" CACHE STRING "Sanitizers for the whole build, e.g. address,undefined (empty: none)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # SMPI programs are shared objects
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

add_compile_options(-Wall -Wextra)
# GCC 12 in C++20 warns -Wrestrict inside libstdc++'s string operator+ (GCC bug 105329, a false
# positive): silence that one warning there only.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12 AND
   CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()
if(RADIXK_SANITIZE)
  add_compile_options(-fsanitize=${RADIXK_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${RADIXK_SANITIZE})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
find_package(PkgConfig REQUIRED)

if(RADIXK_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_subdirectory(compositor)
add_subdirectory(models)
add_subdirectory(platforms)
add_subdirectory(sim)
add_subdirectory(experiments)

# ---- install: headers, libraries and a CMake package -------------------------
install(EXPORT radixkTargets NAMESPACE radixk:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/radixk)
configure_package_config_file(cmake/radixkConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/radixkConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/radixk)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/radixkConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/radixkConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/radixkConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/radixk)
