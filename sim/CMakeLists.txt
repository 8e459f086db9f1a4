# sim/: the programs that run one compositing configuration.

# radixk-serial — the main job in one process: synthetic workload, encoded
# compositing in visibility order, PNG and OpenEXR output. No MPI.
find_package(CLI11 REQUIRED)
add_executable(radixk-serial radixk_serial.cpp)
target_link_libraries(radixk-serial PRIVATE radixk_models radixk_imageio radixk_core CLI11::CLI11)
install(TARGETS radixk-serial RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# radixk-run — one compositing configuration as an MPI program, the same
# source built twice: against Open MPI (an executable for mpirun) and
# against SimGrid SMPI (a shared object that smpirun loads, built the way
# smpicxx builds one: SMPI's mpi.h, -shared, -lsimgrid, -z defs). smpicxx
# also force-includes smpi_helpers.h, whose function-like macros (exit,
# malloc, free, sleep, ...) break C++ headers such as CLI11's App::exit; this
# program needs none of them (its timers are MPI_Wtime, its shared buffers
# are explicit SMPI_SHARED_MALLOC calls), so it is left out.
set(RADIXK_RUN_LIBS radixk_models radixk_imageio radixk_ktable radixk_core CLI11::CLI11 nlohmann_json::nlohmann_json)
find_package(nlohmann_json REQUIRED)
if(RADIXK_BUILD_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)
  add_executable(radixk-run radixk_run.cpp)
  target_link_libraries(radixk-run PRIVATE ${RADIXK_RUN_LIBS} MPI::MPI_CXX)
  target_compile_definitions(radixk-run PRIVATE RADIXK_VERSION="${PROJECT_VERSION}")
  install(TARGETS radixk-run RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
if(RADIXK_BUILD_SMPI)
  pkg_check_modules(SIMGRID REQUIRED IMPORTED_TARGET simgrid>=3.32)
  find_path(RADIXK_SMPI_INCLUDE smpi/smpi.h PATHS ${SIMGRID_INCLUDE_DIRS} /usr/include REQUIRED)
  add_library(radixk-run-smpi SHARED radixk_run.cpp)
  target_include_directories(radixk-run-smpi BEFORE PRIVATE ${RADIXK_SMPI_INCLUDE}/smpi)
  target_compile_definitions(radixk-run-smpi PRIVATE RADIXK_SMPI=1 RADIXK_VERSION="${PROJECT_VERSION}")
  target_link_libraries(radixk-run-smpi PRIVATE ${RADIXK_RUN_LIBS} PkgConfig::SIMGRID)
  target_link_options(radixk-run-smpi PRIVATE -Wl,-z,defs)
  set_target_properties(radixk-run-smpi PROPERTIES PREFIX "lib" OUTPUT_NAME radixk-run-smpi)
  install(TARGETS radixk-run-smpi LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()


# radixk-sim — the launcher: machine -> platform, hostfile, SMPI options,
# compute costs; limit checks; smpirun of libradixk-run-smpi.so, or with
# --engine model the model engine in this process (model_run.cpp; no SimGrid).
if(RADIXK_BUILD_SMPI)
  add_executable(radixk-sim radixk_sim.cpp model_run.cpp)
  target_link_libraries(radixk-sim PRIVATE radixk_platforms radixk_engine radixk_netmodel radixk_models radixk_imageio radixk_ktable radixk_core
                                           CLI11::CLI11 nlohmann_json::nlohmann_json)
  target_compile_definitions(radixk-sim PRIVATE RADIXK_VERSION="${PROJECT_VERSION}"
    RADIXK_RUN_SMPI_BUILD_PATH="$<TARGET_FILE:radixk-run-smpi>"
    RADIXK_RUN_SMPI_INSTALL_PATH="${CMAKE_INSTALL_FULL_LIBDIR}/libradixk-run-smpi.so")
  add_dependencies(radixk-sim radixk-run-smpi radixk_platform_loader)
  install(TARGETS radixk-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# icet-bench (optional, by hand only): the IceT side of docs/vs-icet.md.
add_subdirectory(bench/icet)

# Last: the tests refer to every target above.
if(RADIXK_BUILD_TESTS)
  add_subdirectory(tests)
endif()
