# radixk::core — images, RLE, compositing, schedules, partitions. Standard
# library only (no MPI), built once and shared by the MPI and SMPI builds.
add_library(radixk_core
  src/types.cpp
  src/rle.cpp
  src/serialize.cpp
  src/visibility_order.cpp
  src/schedule.cpp
  src/ktable.cpp
  src/partition.cpp
  src/config.cpp
  src/interlace.cpp
)
add_library(radixk::core ALIAS radixk_core)
set_target_properties(radixk_core PROPERTIES EXPORT_NAME core OUTPUT_NAME radixk_core)
target_include_directories(radixk_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(radixk_core PUBLIC cxx_std_20)

# radixk::imageio — PNG (8-bit, for looking at) and OpenEXR (float, exact).
find_package(PNG REQUIRED)
find_package(OpenEXR REQUIRED)
add_library(radixk_imageio src/imageio.cpp)
add_library(radixk::imageio ALIAS radixk_imageio)
set_target_properties(radixk_imageio PROPERTIES EXPORT_NAME imageio OUTPUT_NAME radixk_imageio)
target_link_libraries(radixk_imageio PUBLIC radixk_core PRIVATE PNG::PNG OpenEXR::OpenEXR)

# radixk::ktable — target-k tables from JSON, plus the shipped tables
# (data/target_k_tables.json, compiled in). Separate so the core stays JSON-free.
find_package(nlohmann_json 3 REQUIRED)
set(RADIXK_KTABLE_JSON_FILE ${CMAKE_CURRENT_SOURCE_DIR}/data/target_k_tables.json)
file(READ ${RADIXK_KTABLE_JSON_FILE} RADIXK_KTABLE_JSON_TEXT)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${RADIXK_KTABLE_JSON_FILE})
configure_file(src/ktable_builtin.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/ktable_builtin.cpp @ONLY)
add_library(radixk_ktable src/ktable_json.cpp ${CMAKE_CURRENT_BINARY_DIR}/ktable_builtin.cpp)
add_library(radixk::ktable ALIAS radixk_ktable)
set_target_properties(radixk_ktable PROPERTIES EXPORT_NAME ktable OUTPUT_NAME radixk_ktable)
# nlohmann_json is header-only and used only inside the .cpp: no install-time dependency.
target_link_libraries(radixk_ktable PUBLIC radixk_core PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
install(FILES ${RADIXK_KTABLE_JSON_FILE} DESTINATION ${CMAKE_INSTALL_DATADIR}/radixk)

install(TARGETS radixk_core radixk_imageio radixk_ktable EXPORT radixkTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/radixk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

if(RADIXK_BUILD_TESTS)
  add_subdirectory(tests)
  if(TARGET test_ktable)
    target_link_libraries(test_ktable PRIVATE radixk_ktable)
    target_compile_definitions(test_ktable PRIVATE RADIXK_KTABLE_JSON_FILE="${RADIXK_KTABLE_JSON_FILE}")
  endif()
endif()
if(RADIXK_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(RADIXK_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# radixk::mpi — the MPI compositor (header-only templates on the pixel
# format: compose.hpp), linked against whichever MPI the user's program
# uses. The simulator builds the same headers against SMPI instead.
add_library(radixk_mpi INTERFACE)
add_library(radixk::mpi ALIAS radixk_mpi)
set_target_properties(radixk_mpi PROPERTIES EXPORT_NAME mpi)
target_link_libraries(radixk_mpi INTERFACE radixk_core)
if(RADIXK_BUILD_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_link_libraries(radixk_mpi INTERFACE MPI::MPI_CXX)
endif()
install(TARGETS radixk_mpi EXPORT radixkTargets)

# The README's minimal example, built against an installed radixk.
if(RADIXK_BUILD_TESTS AND RADIXK_BUILD_MPI)
  add_test(NAME install.minimal_example
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/examples/install_test.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(install.minimal_example PROPERTIES LABELS install TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "frame pixel \\(60, 50\\) = \\(0\\.[0-9]+")
endif()
