# platforms/: machine descriptions (JSON, every figure cited), rank placement, run files, and the
# SimGrid platform library that smpirun loads. See docs/machines.md.

find_package(Boost 1.74 REQUIRED)           # Boost.Graph is header-only
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
pkg_check_modules(SimGrid REQUIRED IMPORTED_TARGET simgrid>=3.32)
find_program(RADIXK_SMPIRUN_EXE smpirun REQUIRED)
find_program(RADIXK_SMPICXX_EXE smpicxx)

set(RADIXK_MACHINES_INSTALL_DIR ${CMAKE_INSTALL_FULL_DATADIR}/radixk/machines)
set(RADIXK_LOADER_NAME ${CMAKE_SHARED_MODULE_PREFIX}radixk_platform_loader${CMAKE_SHARED_MODULE_SUFFIX})
set(RADIXK_LOADER_BUILD ${CMAKE_CURRENT_BINARY_DIR}/${RADIXK_LOADER_NAME})
set(RADIXK_LOADER_INSTALL ${CMAKE_INSTALL_FULL_LIBDIR}/radixk/${RADIXK_LOADER_NAME})

# radixk::platforms — JSON machines, validation, placement, graphs, run files. No SimGrid.
add_library(radixk_platforms STATIC
  src/json_reader.cpp
  src/machine.cpp
  src/placement.cpp
  src/topology.cpp
  src/run_files.cpp
)
add_library(radixk::platforms ALIAS radixk_platforms)
set_target_properties(radixk_platforms PROPERTIES EXPORT_NAME platforms OUTPUT_NAME radixk_platforms)
target_include_directories(radixk_platforms PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Boost.Graph and nlohmann-json are header-only (in /usr/include on Debian): build-tree usage
# requirements only, so the installed target needs nothing but the compiler.
target_link_libraries(radixk_platforms
  PUBLIC $<BUILD_INTERFACE:Boost::headers>
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_compile_features(radixk_platforms PUBLIC cxx_std_20)
target_compile_definitions(radixk_platforms PRIVATE
  RADIXK_MACHINES_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/machines"
  RADIXK_MACHINES_INSTALL_DIR="${RADIXK_MACHINES_INSTALL_DIR}"
  RADIXK_PLATFORM_LOADER_BUILD="${RADIXK_LOADER_BUILD}"
  RADIXK_PLATFORM_LOADER_INSTALL="${RADIXK_LOADER_INSTALL}"
  RADIXK_SMPIRUN="${RADIXK_SMPIRUN_EXE}")

# The SimGrid builder (static, PIC) shared by the platform library and the route tests.
add_library(radixk_platform_builder STATIC src/simgrid_builder.cpp)
target_link_libraries(radixk_platform_builder PUBLIC radixk_platforms PkgConfig::SimGrid)

# The platform library: `smpirun -platform libradixk_platform_loader.so` (reads $RADIXK_MACHINE_FILE).
add_library(radixk_platform_loader MODULE src/loader.cpp)
target_link_libraries(radixk_platform_loader PRIVATE radixk_platform_builder)
set_target_properties(radixk_platform_loader PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} CXX_VISIBILITY_PRESET hidden)
target_link_options(radixk_platform_loader PRIVATE -Wl,-z,defs)

# The command line tool.
add_executable(radixk-platform tools/radixk_platform.cpp)
target_link_libraries(radixk-platform PRIVATE radixk_platforms radixk_ktable CLI11::CLI11)
add_dependencies(radixk-platform radixk_platform_loader)

install(TARGETS radixk_platforms EXPORT radixkTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS radixk_platform_loader LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/radixk)
install(TARGETS radixk-platform RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/radixk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY machines/ DESTINATION ${CMAKE_INSTALL_DATADIR}/radixk/machines FILES_MATCHING PATTERN "*.json")

if(RADIXK_BUILD_TESTS)
  add_subdirectory(tests)
endif()
