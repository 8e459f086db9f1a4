# One GoogleTest executable per test_*.cpp file in this folder (label "models").
file(GLOB RADIXK_MODELS_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${RADIXK_MODELS_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(models_${name} ${src})
  target_link_libraries(models_${name} PRIVATE radixk_models radixk_core GTest::gtest GTest::gtest_main)
  set(props LABELS models)
  if(name STREQUAL "test_cost_model")
    # Its calibration test runs the MPI probe through mpiexec: a TMPDIR of its own, away from
    # the session folder other MPI tests share (see sim/tests/mpiexec_isolated.sh.in).
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/cost-model-tmp)
    list(APPEND props ENVIRONMENT TMPDIR=${CMAKE_CURRENT_BINARY_DIR}/cost-model-tmp)
  endif()
  gtest_discover_tests(models_${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
endforeach()

# Cost model: the quick calibration run needs the command (and the MPI probe when built);
# the machine overload reads the built-in machines through radixk_platforms.
if(TARGET models_test_cost_model)
  add_dependencies(models_test_cost_model radixk-calibrate)
  target_compile_definitions(models_test_cost_model PRIVATE RADIXK_CALIBRATE_EXE="$<TARGET_FILE:radixk-calibrate>")
  if(TARGET radixk-calibrate-mpi)
    target_compile_definitions(models_test_cost_model PRIVATE RADIXK_HAVE_MPI_PROBE=1)
  endif()
endif()
if(TARGET models_test_cost_model_machine)
  target_link_libraries(models_test_cost_model_machine PRIVATE radixk_platforms)
endif()
# Network model: built on the platforms' routes; the fat-tree test reads a platforms test machine.
if(TARGET models_test_netmodel)
  target_link_libraries(models_test_netmodel PRIVATE radixk_netmodel nlohmann_json::nlohmann_json)
  target_compile_definitions(models_test_netmodel PRIVATE
    RADIXK_TEST_PLATFORM_DATA="${PROJECT_SOURCE_DIR}/platforms/tests/data")
endif()
# Model engine's world: coroutine programs on built-in machines.
if(TARGET models_test_engine)
  target_link_libraries(models_test_engine PRIVATE radixk_engine)
endif()
# One frame of the library's round engine for every rank on the model engine.
if(TARGET models_test_engine_frame)
  target_link_libraries(models_test_engine_frame PRIVATE radixk_engine radixk_ktable)
endif()
# The model against SMPI on a few exchange cells (docs/netmodel.md): exact mode (resolve fraction
# 0) and the default wave mode (0.05), bounds on the round-end errors from the validation grid.
if(TARGET netmodel_exchange)
  foreach(cell "intrepid;64;4;1048576" "jaguar;48;4;1000000" "lens;64;8;2097152" "eureka;32;8;2097152")
    list(GET cell 0 m)
    list(GET cell 1 p)
    list(GET cell 2 k)
    list(GET cell 3 b)
    add_test(NAME models_netmodel_smpi_${m}
             COMMAND radixk-netmodel-check --machine ${m} -p ${p} -k ${k} --bytes ${b} --sizes unequal --smpi
                     --resolve-fraction 0 0.05 --max-median 1e-6 0.03 --max-p95 1e-4 0.06 --max-worst 1e-3 0.10)
    set_tests_properties(models_netmodel_smpi_${m} PROPERTIES LABELS "models;smpi" TIMEOUT 120)
  endforeach()
endif()
