# radixk::models — workloads that feed the compositor (the paper's synthetic
# checkerboards; later the volume renderer) and cost models. Pure C++, no MPI.
add_library(radixk_models
  src/synthetic.cpp
  src/cost_model.cpp
  src/volume.cpp
  src/raw_volume.cpp
  src/camera.cpp
  src/kd_partition.cpp
  src/raycast.cpp
  src/footprint.cpp
)
add_library(radixk::models ALIAS radixk_models)
set_target_properties(radixk_models PROPERTIES EXPORT_NAME models OUTPUT_NAME radixk_models)
target_include_directories(radixk_models PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(radixk_models PUBLIC radixk_core)
# Volume renderer: nlohmann_json (header-only) reads raw-volume sidecars, inside the .cpp only.
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(radixk_models PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)

# radixk-volume — renders the procedural supernova (or a raw file) with p
# ranks one block at a time, composites in the kd visibility order, writes PNG.
find_package(CLI11 REQUIRED)
add_executable(radixk-volume tools/radixk_volume.cpp)
target_link_libraries(radixk-volume PRIVATE radixk_models radixk_imageio radixk_core CLI11::CLI11)
install(TARGETS radixk-volume RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

install(TARGETS radixk_models EXPORT radixkTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/radixk DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# ---- compute cost model (docs/cost_model.md) --------------------------------
# The calibration JSON is read with nlohmann-json inside cost_model.cpp only.
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
set(RADIXK_CALIBRATION_INSTALL_DIR ${CMAKE_INSTALL_FULL_DATADIR}/radixk)
target_link_libraries(radixk_models PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
set_property(SOURCE src/cost_model.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  RADIXK_CALIBRATION_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  RADIXK_CALIBRATION_INSTALL_DIR="${RADIXK_CALIBRATION_INSTALL_DIR}")
install(FILES data/calibration-default.json DESTINATION ${CMAKE_INSTALL_DATADIR}/radixk)

# radixk-calibrate: measures the cost model on this host (the real kernels).
add_executable(radixk-calibrate tools/radixk_calibrate.cpp)
find_package(Threads REQUIRED)
target_link_libraries(radixk-calibrate PRIVATE radixk_models radixk_core CLI11::CLI11 nlohmann_json::nlohmann_json
                                               Threads::Threads)
target_compile_definitions(radixk-calibrate PRIVATE RADIXK_BUILD_TYPE="${CMAKE_BUILD_TYPE}")
install(TARGETS radixk-calibrate RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# radixk-calibrate-mpi: the per-message overhead of Open MPI (run by radixk-calibrate under mpirun -np 2).
if(RADIXK_BUILD_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  add_executable(radixk-calibrate-mpi tools/calibrate_mpi_probe.cpp)
  target_link_libraries(radixk-calibrate-mpi PRIVATE MPI::MPI_CXX)
  if(MPIEXEC_EXECUTABLE)
    target_compile_definitions(radixk-calibrate PRIVATE RADIXK_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  endif()
  add_dependencies(radixk-calibrate radixk-calibrate-mpi)
  install(TARGETS radixk-calibrate-mpi RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# ---- network timing model (docs/netmodel.md) ---------------------------------
# Max-min flow model of SMPI's CM02 network over the platform generator's routes; no SimGrid.
add_library(radixk_netmodel src/netmodel.cpp)
add_library(radixk::netmodel ALIAS radixk_netmodel)
set_target_properties(radixk_netmodel PROPERTIES EXPORT_NAME netmodel OUTPUT_NAME radixk_netmodel)
target_include_directories(radixk_netmodel PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(radixk_netmodel PUBLIC radixk_platforms)
install(TARGETS radixk_netmodel EXPORT radixkTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
# Its validation against SMPI: the exchange pattern as an SMPI program (a module smpirun loads,
# built the way smpicxx builds one) and the tool that runs both and compares.
add_executable(radixk-netmodel-check tools/netmodel_check.cpp)
target_link_libraries(radixk-netmodel-check PRIVATE radixk_netmodel CLI11::CLI11)
if(RADIXK_BUILD_SMPI)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(SimGrid REQUIRED IMPORTED_TARGET simgrid>=3.32)
  add_library(netmodel_exchange MODULE tools/netmodel_exchange.cpp)
  set_target_properties(netmodel_exchange PROPERTIES PREFIX "" SUFFIX "")
  target_include_directories(netmodel_exchange PRIVATE /usr/include/smpi)
  target_compile_options(netmodel_exchange PRIVATE -include smpi/smpi_helpers.h)
  target_link_libraries(netmodel_exchange PRIVATE PkgConfig::SimGrid)
  target_link_options(netmodel_exchange PRIVATE -Wl,-z,defs)
  add_dependencies(radixk-netmodel-check netmodel_exchange radixk_platform_loader)
  target_compile_definitions(radixk-netmodel-check PRIVATE RADIXK_NETMODEL_EXCHANGE="$<TARGET_FILE:netmodel_exchange>")
endif()

# ---- model engine's world (docs/netmodel.md, "The model engine's world") -------------------
# Every rank as a coroutine over a ModelTransport; messages timed by NetSim, collectives modelled.
add_library(radixk_engine src/engine.cpp)
add_library(radixk::engine ALIAS radixk_engine)
set_target_properties(radixk_engine PROPERTIES EXPORT_NAME engine OUTPUT_NAME radixk_engine)
target_link_libraries(radixk_engine PUBLIC radixk_netmodel radixk_core)
install(TARGETS radixk_engine EXPORT radixkTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})

if(RADIXK_BUILD_TESTS)
  add_subdirectory(tests)
endif()
