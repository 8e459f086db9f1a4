# libFuzzer target for the wire-format deserializer. libFuzzer needs clang,
# so this target is compiled with clang++ by a custom command whatever the
# project's compiler is; ctest runs it briefly (fuzz.deserialize).
find_program(RADIXK_CLANGXX NAMES clang++ clang++-14)
if(NOT RADIXK_CLANGXX)
  message(WARNING "clang++ not found: the deserializer fuzz target is not built (apt-get install clang libclang-rt-14-dev)")
  return()
endif()

set(fuzz_bin ${CMAKE_CURRENT_BINARY_DIR}/fuzz_deserialize)
set(core_src ${PROJECT_SOURCE_DIR}/compositor/src)
file(GLOB core_headers ${PROJECT_SOURCE_DIR}/compositor/include/radixk/*.hpp)
add_custom_command(
  OUTPUT ${fuzz_bin}
  COMMAND ${RADIXK_CLANGXX} -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
          -I${PROJECT_SOURCE_DIR}/compositor/include
          ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_deserialize.cpp ${core_src}/serialize.cpp ${core_src}/rle.cpp ${core_src}/types.cpp
          -o ${fuzz_bin}
  DEPENDS fuzz_deserialize.cpp ${core_src}/serialize.cpp ${core_src}/rle.cpp ${core_src}/types.cpp ${core_headers}
  COMMENT "Building the deserializer fuzz target with clang++ (libFuzzer)"
  VERBATIM)
add_custom_target(fuzz_deserialize ALL DEPENDS ${fuzz_bin})

add_executable(make_fuzz_corpus make_corpus.cpp)
target_link_libraries(make_fuzz_corpus PRIVATE radixk_core)

if(RADIXK_BUILD_TESTS)
  set(corpus ${CMAKE_CURRENT_BINARY_DIR}/corpus)
  add_test(NAME fuzz.corpus COMMAND ${CMAKE_COMMAND} -E make_directory ${corpus})
  add_test(NAME fuzz.seeds COMMAND make_fuzz_corpus ${corpus})
  set_tests_properties(fuzz.seeds PROPERTIES DEPENDS fuzz.corpus FIXTURES_SETUP fuzz_corpus)
  set_tests_properties(fuzz.corpus PROPERTIES FIXTURES_SETUP fuzz_corpus)
  # Fixed seed and a time budget: about 30 s of mutations from valid pieces.
  add_test(NAME fuzz.deserialize
           COMMAND ${fuzz_bin} -seed=1 -max_total_time=30 -rss_limit_mb=2048 -max_len=4096 -print_final_stats=1 ${corpus})
  set_tests_properties(fuzz.deserialize PROPERTIES FIXTURES_REQUIRED fuzz_corpus LABELS fuzz TIMEOUT 300)
endif()
