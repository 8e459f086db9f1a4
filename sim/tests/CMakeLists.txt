# End-to-end runs of radixk-serial (label "sim").
set(serial $<TARGET_FILE:radixk-serial>)
set(fail_script ${CMAKE_CURRENT_SOURCE_DIR}/expect_fail.sh)
# Every MPI test runs mpiexec through a wrapper that gives the job its own TMPDIR (Open MPI's
# shared session folder races between concurrent jobs; see mpiexec_isolated.sh.in).
if(MPIEXEC_EXECUTABLE)
  configure_file(mpiexec_isolated.sh.in ${CMAKE_CURRENT_BINARY_DIR}/mpiexec_isolated.sh @ONLY
                 FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ
                                  WORLD_EXECUTE)
  set(mpiexec ${CMAKE_CURRENT_BINARY_DIR}/mpiexec_isolated.sh)
endif()

# Encoded compositing equals the serial raster reference, in every format,
# for odd sizes, several boxes, random orders, empty ranks, several batches.
foreach(fmt rgba32f rgba8 rgbaz32f)
  add_test(NAME serial_check_${fmt}
           COMMAND ${serial} --procs 13 --width 97 --height 61 --boxes-per-rank 3 --order random
                   --format ${fmt} --check)
  add_test(NAME serial_check_${fmt}_batches_empty
           COMMAND ${serial} --procs 40 --width 64 --height 48 --zoom 1.5 --empty-fraction 0.3 --order reverse
                   --format ${fmt} --memory-mib 0.05 --check)
endforeach()
add_test(NAME serial_check_streaming_reference
         COMMAND ${serial} --procs 300 --width 512 --height 512 --order random --check)
add_test(NAME serial_writes_files
         COMMAND ${serial} --procs 8 --width 200 --height 100 --format rgbaz32f
                 --out-png ${CMAKE_CURRENT_BINARY_DIR}/serial.png --out-exr ${CMAKE_CURRENT_BINARY_DIR}/serial.exr)
set_tests_properties(serial_check_rgba32f serial_check_rgba8 serial_check_rgbaz32f
                     serial_check_rgba32f_batches_empty serial_check_rgba8_batches_empty
                     serial_check_rgbaz32f_batches_empty serial_check_streaming_reference
                     PROPERTIES PASS_REGULAR_EXPRESSION ": PASS" FAIL_REGULAR_EXPRESSION "FAIL" LABELS sim)
set_tests_properties(serial_writes_files PROPERTIES PASS_REGULAR_EXPRESSION "serial\\.exr \\(OpenEXR" LABELS sim)

# Bad input: a clear error and a non-zero exit before any work.
set(bad_procs --procs 0)
set(bad_width --width 0 --height 10)
set(bad_height --width 10 --height -3)
set(bad_mp --megapixels -1)
set(bad_zoom --zoom 0)
set(bad_format --format rgb16)
set(bad_order --order sideways)
set(bad_outdir --procs 2 --width 8 --height 8 --out-png /nonexistent-radixk-dir/x.png)
set(bad_both_sizes --megapixels 4 --width 10 --height 10)
set(bad_seed --procs 2 --width 8 --height 8 --seed -1)
set(pat_seed "--seed: '-1' is not a whole number")
set(pat_procs "p = 0")
set(pat_width "at least 1")
set(pat_height "at least 1")
set(pat_mp "megapixels")
set(pat_zoom "zoom")
set(pat_format "format")
set(pat_order "order")
set(pat_outdir "nonexistent-radixk-dir.*No such file")
set(pat_both_sizes "excludes")
foreach(case procs width height mp zoom format order outdir both_sizes seed)
  add_test(NAME serial_rejects_${case} COMMAND sh ${fail_script} "${pat_${case}}" ${serial} ${bad_${case}})
  set_tests_properties(serial_rejects_${case} PROPERTIES LABELS sim)
endforeach()

# --------------------------------------------------------------------------
# radixk-run under Open MPI: np 1..4, every algorithm, balancing on and off,
# random visibility orders; each run checks the gathered image against the
# serial reference composite (--check) and its own invariants (bytes sent ==
# bytes received, every final pixel owned once); any failure exits non-zero.
if(TARGET radixk-run)
  set(run_common --width 67 --height 41 --boxes-per-rank 2 --empty-fraction 0.25 --order random --check --quiet)
  foreach(np 1 2 3 4)
    foreach(alg radixk binary-swap direct-send)
      set(kopt --k 2)
      if(alg STREQUAL "direct-send")
        set(kopt)  # one round of k = p: a --k is refused
      endif()
      foreach(lb off on)
        add_test(NAME mpi_np${np}_${alg}_lb${lb}
                 COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} ${np} --oversubscribe
                         $<TARGET_FILE:radixk-run> --algorithm ${alg} ${kopt} --lb ${lb} --seed ${np} ${run_common})
        set_tests_properties(mpi_np${np}_${alg}_lb${lb} PROPERTIES LABELS mpi
                             ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
      endforeach()
    endforeach()
  endforeach()
  # Every pixel format, and a k list, at np 4.
  foreach(fmt rgba8 rgbaz32f)
    add_test(NAME mpi_np4_${fmt}
             COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 4 --oversubscribe $<TARGET_FILE:radixk-run>
                     --format ${fmt} --k 2,2 --lb on ${run_common})
    set_tests_properties(mpi_np4_${fmt} PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
  # Bad input: every rank refuses, rank 0 says why, the exit is non-zero.
  set(run_bad_klist --k 3,3)
  set(run_bad_k1 --k 1)
  set(run_bad_kbig --k 8,8)
  set(run_bad_ktarget --k 16)
  set(run_bad_alg --algorithm tree)
  set(run_bad_machine --k auto --machine nowhere)
  set(run_bad_out --output /nonexistent-radixk-dir/x.exr)
  set(run_bad_auto --k auto)
  set(pat_run_bad_klist "product.*4|4.*product")
  set(pat_run_bad_k1 "bad k .1.: use auto, a target k >= 2")
  set(pat_run_bad_kbig "product|factor")
  set(pat_run_bad_ktarget "larger than the 4 ranks")
  set(pat_run_bad_alg "unknown algorithm")
  set(pat_run_bad_machine "nowhere")
  set(pat_run_bad_out "nonexistent-radixk-dir")
  set(pat_run_bad_auto "table")
  foreach(case klist k1 kbig ktarget alg machine out auto)
    add_test(NAME mpi_rejects_${case}
             COMMAND sh ${fail_script} "${pat_run_bad_${case}}" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 4
                     --oversubscribe $<TARGET_FILE:radixk-run> --width 16 --height 16 ${run_bad_${case}})
    set_tests_properties(mpi_rejects_${case} PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
endif()

# --------------------------------------------------------------------------
# radixk-run under SMPI on a 256-node test cluster: awkward process counts,
# several k lists each, random orders, empty ranks, several boxes per rank,
# zoom 0.5 and 1.0, balancing on and off; every run --check'ed.
if(TARGET radixk-run-smpi)
  set(smpi_run sh ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh $<TARGET_FILE:radixk-run-smpi>)
  set(smpi_common --width 96 --height 71 --boxes-per-rank 3 --empty-fraction 0.2 --order random --check --quiet)
  # p and its k lists ("-" = binary swap, "d" = direct-send); lb on where p <= 128.
  set(cases
    "1:2" "2:2" "3:3:-" "5:5:-" "6:2,3:3,2:-" "7:7:-" "8:2,4:8:2,2,2" "12:3,4:2,6:12:-" "16:4,4:2,8:16"
    "27:3,9:3,3,3:27:-" "64:8,8:4,16:2,2,2,2,2,2" "100:10,10:4,25:2,2,5,5:-" "128:2,64:8,16:d"
    "255:3,5,17:15,17:-" "256:16,16:4,4,4,4:2,128")
  foreach(c ${cases})
    string(REPLACE ":" ";" parts "${c}")
    list(GET parts 0 p)
    list(REMOVE_AT parts 0)
    set(i 0)
    foreach(k ${parts})
      math(EXPR i "${i} + 1")
      if(k STREQUAL "-")
        set(kargs --algorithm binary-swap)
      elseif(k STREQUAL "d")
        set(kargs --algorithm direct-send)
      else()
        set(kargs --k ${k})
      endif()
      math(EXPR odd "${i} % 2")
      if(odd)
        set(zoom 1.0)
      else()
        set(zoom 0.5)
      endif()
      set(lb off)
      if(p LESS_EQUAL 128 AND NOT odd)
        set(lb on)
      endif()
      add_test(NAME smpi_p${p}_${i} COMMAND ${smpi_run} ${p} ${kargs} --zoom ${zoom} --lb ${lb} --seed ${i} ${smpi_common})
      set_tests_properties(smpi_p${p}_${i} PROPERTIES LABELS smpi TIMEOUT 300)
    endforeach()
  endforeach()
endif()

# Small receive buffers: most pieces are announced first and sent in a
# second message (the bounded receive policy), for the rounds, the fold and
# the redistribution.
if(TARGET radixk-run)
  foreach(alg radixk binary-swap)
    set(kopt --k 3)
    if(alg STREQUAL "binary-swap")
      set(kopt)  # k = 2 always: another --k is refused
    endif()
    add_test(NAME mpi_np3_${alg}_bounded_receive
             COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 3 --oversubscribe $<TARGET_FILE:radixk-run>
                     --algorithm ${alg} ${kopt} --lb on --receive bounded:256 ${run_common})
    set_tests_properties(mpi_np3_${alg}_bounded_receive PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
endif()
if(TARGET radixk-run-smpi)
  add_test(NAME smpi_p24_bounded_receive COMMAND ${smpi_run} 24 --k 2,3,4 --lb on --receive bounded:512 ${smpi_common})
  add_test(NAME smpi_p12_bswap_bounded_receive
           COMMAND ${smpi_run} 12 --algorithm binary-swap --lb on --receive bounded:48 ${smpi_common})
  set_tests_properties(smpi_p24_bounded_receive smpi_p12_bswap_bounded_receive PROPERTIES LABELS smpi)
endif()

# Predicted-timing regression: a small grid of simulated runs on the lens and
# intrepid models compared with golden_timings.json (regenerate with
# sim/tests/golden_timings.py --sim build/sim/radixk-sim --regenerate).
if(TARGET radixk-sim)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME golden_timings
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/golden_timings.py --sim $<TARGET_FILE:radixk-sim>)
  set_tests_properties(golden_timings PROPERTIES LABELS golden TIMEOUT 900)
  # Real and modeled payloads: the same messages exactly, the same simulated
  # time within 2%, on a modelled machine with compute costs charged.
  add_test(NAME modeled_matches_real
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/modeled_vs_real.py --sim $<TARGET_FILE:radixk-sim>)
  set_tests_properties(modeled_matches_real PROPERTIES LABELS golden TIMEOUT 900)
  # A --ktable file with several tables (the paper's): radixk-sim picks the one named after
  # the machine. eureka p = 16 at 4 MP is 8 (8x2); lens's table would say 16.
  add_test(NAME sim_ktable_file_with_several_tables
           COMMAND $<TARGET_FILE:radixk-sim> --machine eureka --procs 16 --megapixels 4 --k auto --lb off
                   --payload modeled --ktable ${PROJECT_SOURCE_DIR}/compositor/data/target_k_tables.json
                   --run-dir ${CMAKE_CURRENT_BINARY_DIR}/ktable-several)
  set_tests_properties(sim_ktable_file_with_several_tables PROPERTIES LABELS sim TIMEOUT 120
                       PASS_REGULAR_EXPRESSION "k=\\[8,2\\]")
endif()

# --------------------------------------------------------------------------
# --workload volume: each rank ray-casts its kd block of a small procedural
# volume, the ranks composite in the kd visibility order, and --check
# compares the gathered image with the single-pass serial render of the whole
# volume (radixk-volume --check's reference and tolerance). Odd image sizes,
# the three zoom levels, primes and non-powers of two.
set(volume_common --workload volume --volume 40x36x44 --width 90 --height 70 --check --quiet)
if(TARGET radixk-run)
  set(volume_mpi_cases "4:--k 2 --lb off --zoom 1.5" "4:--k 4 --lb on --zoom 2.0"
                       "3:--k 3 --lb off --zoom 1.0" "4:--algorithm binary-swap --lb off --zoom 1.5")
  set(i 0)
  foreach(c ${volume_mpi_cases})
    math(EXPR i "${i} + 1")
    string(FIND "${c}" ":" colon)
    string(SUBSTRING "${c}" 0 ${colon} np)
    math(EXPR colon "${colon} + 1")
    string(SUBSTRING "${c}" ${colon} -1 extra)
    separate_arguments(extra)
    add_test(NAME mpi_volume_np${np}_${i}
             COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} ${np} --oversubscribe $<TARGET_FILE:radixk-run>
                     ${extra} ${volume_common})
    set_tests_properties(mpi_volume_np${np}_${i} PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
  add_test(NAME mpi_volume_rejects_order
           COMMAND sh ${fail_script} "kd blocks" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 2 --oversubscribe
                   $<TARGET_FILE:radixk-run> --workload volume --volume 16 --width 16 --height 16 --order random)
  set_tests_properties(mpi_volume_rejects_order PROPERTIES LABELS mpi
                       ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
endif()
if(TARGET radixk-run-smpi)
  set(smpi_run sh ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh $<TARGET_FILE:radixk-run-smpi>)
  add_test(NAME smpi_volume_p7 COMMAND ${smpi_run} 7 --k 7 --lb off --zoom 1.0 ${volume_common})
  add_test(NAME smpi_volume_p12 COMMAND ${smpi_run} 12 --k 4,3 --lb on --zoom 1.5 ${volume_common})
  add_test(NAME smpi_volume_p16 COMMAND ${smpi_run} 16 --k 4 --lb off --zoom 2.0 --perspective ${volume_common})
  set_tests_properties(smpi_volume_p7 smpi_volume_p12 smpi_volume_p16 PROPERTIES LABELS smpi TIMEOUT 120)
  # Real (rendered) and modeled (projected footprint, no pixels) payloads of
  # the same frames: what must agree does (schedule, k, ownership) and what
  # differs is bounded (see the script).
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME smpi_volume_modeled_vs_real
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/volume_modeled_vs_real.py
                   --runner ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh --so $<TARGET_FILE:radixk-run-smpi>
                   --out ${CMAKE_CURRENT_BINARY_DIR}/volume_modeled_vs_real)
  set_tests_properties(smpi_volume_modeled_vs_real PROPERTIES LABELS smpi TIMEOUT 120)
endif()

# --------------------------------------------------------------------------
# --interlace rows:B (compositor/include/radixk/interlace.hpp): blocks of
# rows permuted before the rounds, restored to their real owners after them.
# Every run --check'ed against the serial reference (and the invariants:
# bytes sent == received, including the restore; pieces tile the real frame).
if(TARGET radixk-run)
  set(il_common --width 67 --height 41 --boxes-per-rank 2 --empty-fraction 0.25 --order random --check --quiet)
  foreach(np 1 2 3 4)
    foreach(alg radixk binary-swap direct-send)
      foreach(b 1 5)
        set(il_k --k 2)
        if(alg STREQUAL "direct-send")
          set(il_k)  # direct-send takes no --k
        endif()
        add_test(NAME mpi_np${np}_${alg}_interlace${b}
                 COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} ${np} --oversubscribe
                         $<TARGET_FILE:radixk-run> --algorithm ${alg} ${il_k} --lb off --interlace rows:${b}
                         --seed ${np} ${il_common})
        set_tests_properties(mpi_np${np}_${alg}_interlace${b} PROPERTIES LABELS mpi
                             ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
      endforeach()
    endforeach()
  endforeach()
  # Blocks as tall as the image (nothing moves), a k list with rgba8 and
  # small receive buffers (the restore's pieces announced first), a volume.
  set(il_extra_np3_height --k 3 --interlace rows:41 ${il_common})
  set(il_extra_np4_rgba8_bounded --k 2,2 --format rgba8 --receive bounded:256 --interlace rows:3 ${il_common})
  set(il_extra_np4_volume --k 4 --interlace rows:2 ${volume_common})
  foreach(case np3_height np4_rgba8_bounded np4_volume)
    string(REGEX MATCH "^np([0-9]+)" _ ${case})
    add_test(NAME mpi_interlace_${case}
             COMMAND ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} ${CMAKE_MATCH_1} --oversubscribe
                     $<TARGET_FILE:radixk-run> --lb off ${il_extra_${case}})
    set_tests_properties(mpi_interlace_${case} PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
  # Bad values are refused before any work, with the reason.
  set(il_bad_zero --interlace rows:0)
  set(il_bad_tall --interlace rows:17)
  set(il_bad_garbage --interlace rows:x2)
  set(il_bad_kind --interlace cols:2)
  set(il_bad_lb_on --interlace rows:2 --lb on)
  set(il_bad_lb_auto --interlace rows:2 --lb auto)
  set(pat_il_bad_zero "rows:B with B >= 1")
  set(pat_il_bad_tall "B <= 16")
  set(pat_il_bad_garbage "bad interlace 'rows:x2'")
  set(pat_il_bad_kind "bad interlace 'cols:2'")
  set(pat_il_bad_lb_on "use --lb off with --interlace")
  set(pat_il_bad_lb_auto "use --lb off with --interlace")
  foreach(case zero tall garbage kind lb_on lb_auto)
    add_test(NAME mpi_rejects_interlace_${case}
             COMMAND sh ${fail_script} "${pat_il_bad_${case}}" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 2
                     --oversubscribe $<TARGET_FILE:radixk-run> --width 16 --height 16 --k 2 ${il_bad_${case}})
    set_tests_properties(mpi_rejects_interlace_${case} PROPERTIES LABELS mpi
                         ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1")
  endforeach()
endif()
if(TARGET radixk-run-smpi)
  # Primes, a fold (binary swap at 12 and 100), more ranks than blocks.
  set(il_smpi_cases "7:--k 7 --interlace rows:1" "12:--algorithm binary-swap --interlace rows:2"
                    "24:--k 2,3,4 --interlace rows:5 --receive bounded:512" "31:--k 31 --interlace rows:3"
                    "100:--algorithm binary-swap --interlace rows:1" "64:--k 8 --interlace rows:71")
  set(i 0)
  foreach(c ${il_smpi_cases})
    math(EXPR i "${i} + 1")
    string(FIND "${c}" ":" colon)
    string(SUBSTRING "${c}" 0 ${colon} p)
    math(EXPR colon "${colon} + 1")
    string(SUBSTRING "${c}" ${colon} -1 extra)
    separate_arguments(extra)
    add_test(NAME smpi_interlace_p${p}_${i} COMMAND ${smpi_run} ${p} ${extra} --lb off ${smpi_common})
    set_tests_properties(smpi_interlace_p${p}_${i} PROPERTIES LABELS smpi TIMEOUT 300)
  endforeach()
endif()
if(TARGET radixk-sim)
  # Modeled (index-only) and real payloads of interlaced frames: the same
  # messages and bytes per round (the restore included), the same
  # simulated time within 2%; the real runs --check'ed.
  add_test(NAME interlace_modeled_matches_real
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/interlace_modeled_vs_real.py
                   --sim $<TARGET_FILE:radixk-sim> --out ${CMAKE_CURRENT_BINARY_DIR}/interlace_modeled_vs_real)
  set_tests_properties(interlace_modeled_matches_real PROPERTIES LABELS smpi TIMEOUT 300)
  # radixk-sim passes --interlace on; radixk-run refuses a bad one there too.
  add_test(NAME sim_rejects_interlace_tall
           COMMAND sh ${fail_script} "B <= 64" $<TARGET_FILE:radixk-sim> --machine lens --procs 4 --width 64
                   --height 64 --k 2 --interlace rows:65 --run-dir ${CMAKE_CURRENT_BINARY_DIR}/interlace-bad)
  set_tests_properties(sim_rejects_interlace_tall PROPERTIES LABELS smpi TIMEOUT 60)
endif()
# Bad input and faults (issue 11): each refused before any work with a
# message naming the option and the fix; outputs that fail end every rank
# (TIMEOUT: a hang fails the test).
set(ompi_env "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
set(bad_run_phase_log --phase-log /nonexistent-radixk-dir/x.csv)
set(bad_run_json_proc --json /proc/radixk-x.json)
set(bad_run_output_proc --output /proc/radixk-x.png)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/a-folder.json)
set(bad_run_json_folder --json ${CMAKE_CURRENT_BINARY_DIR}/a-folder.json)
set(bad_run_save_inputs --save-inputs /proc/radixk-x)
set(bad_run_megapixels0 --megapixels 0)
set(bad_run_size0 --width 0 --height 0)
set(bad_run_seed_neg --seed -1)
set(bad_run_receive_neg --receive bounded:-5)
set(bad_run_lb_threshold_neg --lb-threshold -0.5)
set(bad_run_lb_threshold_nan --lb-threshold nan)
set(bad_run_k_bswap --algorithm binary-swap --k 4)
set(bad_run_k_dsend --algorithm direct-send --k 2)
set(bad_run_same_output --json same-output.json --phase-log ./same-output.json)
set(bad_run_ktable_folder --ktable ${CMAKE_CURRENT_SOURCE_DIR})
set(bad_run_costs_folder --costs ${CMAKE_CURRENT_SOURCE_DIR})
set(pat_run_phase_log "--phase-log '/nonexistent-radixk-dir/x.csv': folder .* does not exist")
set(pat_run_json_proc "--json '/proc/radixk-x.json': cannot create a file")
set(pat_run_output_proc "/proc/radixk-x.png")
set(pat_run_json_folder "--json '.*a-folder.json': is a folder")
set(pat_run_save_inputs "--save-inputs '/proc/radixk-x': cannot create")
set(pat_run_megapixels0 "--megapixels 0: the image needs more than 0")
set(pat_run_size0 "--width 0: the image needs at least 1 pixel")
set(pat_run_seed_neg "--seed: '-1' is not a whole number")
set(pat_run_receive_neg "bounded:-5.*whole number of bytes")
set(pat_run_lb_threshold_neg "--lb-threshold -0.5: .*0 < L <= 1")
set(pat_run_lb_threshold_nan "--lb-threshold nan: .*0 < L <= 1")
set(pat_run_k_bswap "--k 4 with --algorithm binary-swap")
set(pat_run_k_dsend "--k 2 with --algorithm direct-send")
set(pat_run_same_output "--json and --phase-log both write 'same-output.json'")
set(pat_run_ktable_folder "--ktable '.*': is a folder; give the file")
set(pat_run_costs_folder "--costs '.*': is a folder; give the file")
set(run_cases phase_log json_proc output_proc json_folder save_inputs megapixels0 size0 seed_neg receive_neg
              lb_threshold_neg lb_threshold_nan k_bswap k_dsend same_output ktable_folder costs_folder)
foreach(case ${run_cases})
  # a size and k where the case does not set them itself
  set(size --width 16 --height 16 --k 3)
  if(case MATCHES "megapixels0|size0")
    set(size --k 3)
  elseif(case MATCHES "^k_")
    set(size --width 16 --height 16)
  endif()
  if(TARGET radixk-run)
    add_test(NAME mpi_rejects_${case}
             COMMAND sh ${fail_script} "${pat_run_${case}}" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 3
                     $<TARGET_FILE:radixk-run> --quiet ${size} ${bad_run_${case}})
    set_tests_properties(mpi_rejects_${case} PROPERTIES LABELS mpi TIMEOUT 120 ENVIRONMENT "${ompi_env}")
  endif()
  if(TARGET radixk-run-smpi)
    add_test(NAME smpi_rejects_${case}
             COMMAND sh ${fail_script} "${pat_run_${case}}" sh ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh
                     $<TARGET_FILE:radixk-run-smpi> 3 --quiet ${size} ${bad_run_${case}})
    set_tests_properties(smpi_rejects_${case} PROPERTIES LABELS smpi TIMEOUT 120)
  endif()
endforeach()
if(TARGET radixk-run)
  add_test(NAME mpi_late_write_failure_ends_all_ranks
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/late_write_fails.sh mpi ${mpiexec} $<TARGET_FILE:radixk-run>)
  set_tests_properties(mpi_late_write_failure_ends_all_ranks PROPERTIES LABELS mpi TIMEOUT 120
                       ENVIRONMENT "${ompi_env}")
endif()
if(TARGET radixk-run-smpi)
  add_test(NAME smpi_late_write_failure_ends_all_ranks
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/late_write_fails.sh smpi ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh
                   $<TARGET_FILE:radixk-run-smpi>)
  set_tests_properties(smpi_late_write_failure_ends_all_ranks PROPERTIES LABELS smpi TIMEOUT 120)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME smpi_volume_raw_modeled_sees_data
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/volume_raw_modeled.py
                   --runner ${CMAKE_CURRENT_SOURCE_DIR}/smpi_run.sh --so $<TARGET_FILE:radixk-run-smpi>)
  set_tests_properties(smpi_volume_raw_modeled_sees_data PROPERTIES LABELS smpi TIMEOUT 120)
endif()
if(TARGET radixk-sim)
  add_test(NAME sim_concurrent_runs_own_folders
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/concurrent_runs.py --sim $<TARGET_FILE:radixk-sim>)
  set_tests_properties(sim_concurrent_runs_own_folders PROPERTIES LABELS sim TIMEOUT 120)
  # radixk-sim: its own options, and radixk-run's checked before the simulation (radixk-run's message).
  set(sim_base --machine lens --procs 4 --width 16 --height 16 --k 2 --payload modeled)
  set(bad_sim_json_proc ${sim_base} --json /proc/radixk-x.json)
  set(bad_sim_phase_log ${sim_base} --phase-log /nonexistent-radixk-dir/x.csv)
  set(bad_sim_rpn0 ${sim_base} --ranks-per-node 0)
  set(bad_sim_placement_seed_neg ${sim_base} --placement-seed -1)
  set(bad_sim_run_option ${sim_base} --lb-threshold 7)
  set(pat_sim_json_proc "radixk-sim: error: --json '/proc/radixk-x.json': cannot create")
  set(pat_sim_phase_log "radixk-run: error: --phase-log '/nonexistent-radixk-dir/x.csv': folder")
  set(pat_sim_rpn0 "--ranks-per-node: '0' is not a whole number >= 1")
  set(pat_sim_placement_seed_neg "--placement-seed: '-1' is not a whole number")
  set(pat_sim_run_option "radixk-run: error: --lb-threshold 7")
  set(bad_sim_unknown_option ${sim_base} --no-such-option 3)
  set(pat_sim_unknown_option "not expected:.*--no-such-option")
  set(bad_sim_run_dir ${sim_base} --run-dir /proc/radixk-x)
  set(pat_sim_run_dir "--run-dir '/proc/radixk-x': cannot create this folder")
  set(bad_sim_run_dir_file ${sim_base} --run-dir ${fail_script})
  set(bad_sim_calibration_folder ${sim_base} --calibration ${CMAKE_CURRENT_SOURCE_DIR})
  set(pat_sim_calibration_folder "--calibration '.*': is a folder; give the file")
  set(bad_sim_ktable_folder ${sim_base} --ktable ${CMAKE_CURRENT_SOURCE_DIR})
  set(pat_sim_ktable_folder "--ktable '.*': is a folder; give the file")
  set(pat_sim_run_dir_file "--run-dir '.*expect_fail.sh': cannot create this folder")
  # Machine files edited from lens.json: an unknown target-k table, a number no double holds.
  file(READ ${PROJECT_SOURCE_DIR}/platforms/machines/lens.json lens_json)
  string(REPLACE "\"target_k_table\": \"lens\"" "\"target_k_table\": \"no-such-table\"" lens_bad_table "${lens_json}")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/lens-bad-table.json "${lens_bad_table}")
  string(REPLACE "\"value\": 32, \"unit\": \"nodes\"" "\"value\": 1e400, \"unit\": \"nodes\"" lens_overflow "${lens_json}")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/lens-overflow.json "${lens_overflow}")
  string(REPLACE "--machine;lens" "--machine;${CMAKE_CURRENT_BINARY_DIR}/lens-bad-table.json" bad_sim_table "${sim_base}")
  string(REPLACE "--machine;lens" "--machine;${CMAKE_CURRENT_BINARY_DIR}/lens-overflow.json" bad_sim_overflow "${sim_base}")
  set(pat_sim_table "lens-bad-table.json: at /target_k_table: expected the name of a target-k table")
  set(pat_sim_overflow "lens-overflow.json: at /nodes/value \\(line 6, column [0-9]+\\): expected a finite number")
  foreach(case json_proc phase_log rpn0 placement_seed_neg run_option table overflow unknown_option run_dir
               run_dir_file calibration_folder ktable_folder)
    add_test(NAME sim_rejects_${case} COMMAND sh ${fail_script} "${pat_sim_${case}}" $<TARGET_FILE:radixk-sim>
                                              ${bad_sim_${case}})
    set_tests_properties(sim_rejects_${case} PROPERTIES LABELS sim TIMEOUT 120
                         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endforeach()
endif()
# Saved inputs (--save-inputs, --inputs), --start, --warmup and the results
# files: save then load composites bit-identical images in every format;
# folders that do not match the run, or whose files are missing, cut short,
# of another size or format, are refused on every rank before any work,
# naming the file.
if(TARGET radixk-run)
  set(run_env "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
  foreach(fmt rgba32f rgba8 rgbaz32f)
    add_test(NAME mpi_inputs_roundtrip_${fmt}
             COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/inputs_roundtrip.sh ${mpiexec} $<TARGET_FILE:radixk-run>
                     ${CMAKE_CURRENT_BINARY_DIR}/inputs-roundtrip-${fmt} ${fmt})
    set_tests_properties(mpi_inputs_roundtrip_${fmt} PROPERTIES LABELS mpi ENVIRONMENT "${run_env}")
  endforeach()
  set(bad_dir ${CMAKE_CURRENT_BINARY_DIR}/bad-inputs)
  add_test(NAME mpi_inputs_make_bad
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/make_bad_inputs.sh ${mpiexec} $<TARGET_FILE:radixk-run> ${bad_dir})
  set_tests_properties(mpi_inputs_make_bad PROPERTIES LABELS mpi ENVIRONMENT "${run_env}" FIXTURES_SETUP bad_inputs)
  # case: ranks, folder (under bad_dir), extra options, pattern of the error
  set(f1 "input-rank000001\\.exr")
  set(in_p "2|good||holds the inputs of p = 3 ranks, this run has 2")
  set(in_size "3|good|--width 32 --height 30|holds 40x30 images.*32x30")
  set(in_format "3|good|--format rgba8|holds rgba32f images, --format asks for rgba8")
  set(in_missing "3|missing||rank 1's file .*${f1}' is missing")
  set(in_truncated "3|truncated||rank 1: read_exr: .*${f1}'.*Error reading pixel data")
  set(in_damaged "3|damaged||rank 1: .*${f1}': not a readable OpenEXR file")
  set(in_filesize "3|size||rank 1: .*${f1}' is 41x30, inputs.json records 40x30")
  set(in_channels "3|channels||rank 1: .*${f1}' has Z channel, but inputs.json records format rgba32f")
  set(in_norank "3|norank||lists 2 files, p is 3 \\(a rank is missing\\)")
  set(in_boxes "3|boxes||rank 1: .*${f1}' has a nonempty pixel at .* outside rank 1's boxes")
  set(in_nojson "3|nojson||inputs.json' is missing")
  set(in_collective "3|missing||1 rank\\(s\\) could not use their input file")
  set(in_seed "3|good|--seed 4|--seed describes generated images")
  foreach(case p size format missing truncated damaged filesize channels norank boxes nojson collective seed)
    string(REPLACE "|" ";" parts "${in_${case}}")
    list(GET parts 0 np)
    list(GET parts 1 folder)
    list(GET parts 2 extra)
    list(GET parts 3 pattern)
    separate_arguments(extra)
    add_test(NAME mpi_inputs_rejects_${case}
             COMMAND sh ${fail_script} "${pattern}" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} ${np} --oversubscribe
                     $<TARGET_FILE:radixk-run> --inputs ${bad_dir}/${folder} --k 3 ${extra})
    set_tests_properties(mpi_inputs_rejects_${case} PROPERTIES LABELS mpi ENVIRONMENT "${run_env}"
                         FIXTURES_REQUIRED bad_inputs)
  endforeach()
  # Options of the results file and the timer.
  set(opt_json "--json out.txt|name it NAME.json")
  set(opt_start "--start framebuffer|--start: framebuffer not in")
  set(opt_warmup "--warmup -1|--warmup: Value -1 not in range 0")
  foreach(case json start warmup)
    string(REPLACE "|" ";" parts "${opt_${case}}")
    list(GET parts 0 extra)
    list(GET parts 1 pattern)
    separate_arguments(extra)
    add_test(NAME mpi_rejects_${case}_option
             COMMAND sh ${fail_script} "${pattern}" ${mpiexec} ${MPIEXEC_NUMPROC_FLAG} 2 --oversubscribe
                     $<TARGET_FILE:radixk-run> --width 16 --height 16 ${extra})
    set_tests_properties(mpi_rejects_${case}_option PROPERTIES LABELS mpi ENVIRONMENT "${run_env}")
  endforeach()
endif()
if(TARGET radixk-run)
  add_test(NAME mpi_buffers_reused_across_frames
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/buffers_reused.sh ${mpiexec} $<TARGET_FILE:radixk-run>
                   ${CMAKE_CURRENT_BINARY_DIR}/buffers-reused)
  set_tests_properties(mpi_buffers_reused_across_frames PROPERTIES LABELS mpi ENVIRONMENT "${run_env}")
endif()
if(TARGET radixk-sim)
  # --start raster under SMPI: the charged encode is in the frame (encode_s > 0,
  # total_s includes it); it once read the clock before charging.
  set(_sr ${CMAKE_CURRENT_BINARY_DIR}/start-raster-smpi)
  add_test(NAME smpi_start_raster_charges_encode
           COMMAND sh -c "rm -rf '${_sr}' && mkdir -p '${_sr}' && '$<TARGET_FILE:radixk-sim>' --machine lens --procs 4 --width 64 --height 64 --k 2 --start raster --quiet --json '${_sr}/r.json' --run-dir '${_sr}/run' && /usr/bin/python3 -c \"import json,sys; r=json.load(open('${_sr}/r.json'))['repetitions'][0]; e=r['phases']['encode_s']; sys.exit(0 if e > 0 and r['total_s'] >= e else 'encode_s %g, total_s %g' % (e, r['total_s']))\"")
  set_tests_properties(smpi_start_raster_charges_encode PROPERTIES LABELS smpi TIMEOUT 120)
endif()
if(TARGET radixk-sim)
  # radixk-sim --engine model: what it cannot honour is refused before any work, naming
  # --engine smpi; an unknown engine is refused; a p whose memory estimate exceeds the host's
  # (100000 boxes per rank: about 1.6 MB of index per rank at 32,768 ranks) is refused with the
  # estimate (--dry-run: nothing would be simulated if it were not).
  set(model_base --machine lens --procs 4 --width 16 --height 16 --k 2 --engine model)
  set(bad_model_engine --machine lens --procs 4 --width 16 --height 16 --k 2 --engine fast)
  set(pat_model_engine "--engine 'fast': use smpi .* or model")
  set(bad_model_payload_real ${model_base} --payload real)
  set(pat_model_payload_real "--payload real: the model engine composites indices only.*use --engine smpi")
  set(bad_model_trace ${model_base} --trace)
  set(pat_model_trace "--trace writes SimGrid's Paje trace.*use --engine smpi")
  set(bad_model_cfg ${model_base} --cfg surf/precision:1e-9)
  set(pat_model_cfg "--cfg sets SimGrid options.*use --engine smpi")
  set(bad_model_check ${model_base} --check)
  set(pat_model_check "--check compares real pixels.*use --engine smpi")
  set(bad_model_output ${model_base} --output model-x.png)
  set(pat_model_output "--output writes the gathered picture.*use --engine smpi")
  set(bad_model_save_inputs ${model_base} --save-inputs model-saved)
  set(pat_model_save_inputs "--save-inputs writes real pixels.*use --engine smpi")
  set(bad_model_inputs ${model_base} --inputs ${CMAKE_CURRENT_SOURCE_DIR})
  set(pat_model_inputs "--inputs composites saved pictures.*use --engine smpi")
  set(bad_model_start_raster ${model_base} --start raster)
  set(pat_model_start_raster "--start raster encodes real framebuffers.*use --engine smpi")
  set(bad_model_phase_log ${model_base} --phase-log model-x.csv)
  set(pat_model_phase_log "--phase-log .*use --engine smpi")
  set(bad_model_fattree --machine ${PROJECT_SOURCE_DIR}/platforms/tests/data/whatif_fattree.json --procs 4
                        --width 16 --height 16 --k 2 --engine model)
  set(pat_model_fattree "the model engine cannot route it.*use --engine smpi")
  set(bad_model_run_option ${model_base} --lb-threshold 7)
  set(pat_model_run_option "--lb-threshold 7: the L threshold")
  set(bad_model_memory --machine intrepid --procs 32768 --megapixels 64 --boxes-per-rank 100000 --k auto
                       --engine model --dry-run)
  set(pat_model_memory "--procs 32768: the model engine would need about [0-9.]+ GiB \\(estimate: [0-9]+ KiB per rank\\)")
  # Balancing gathers every rank's boxes (once, shared by the ranks): 2.6 G boxes here, 195 GiB.
  set(bad_model_memory_lb --machine jaguar --procs 32768 --megapixels 8 --boxes-per-rank 80000 --k auto --lb on
                          --engine model --dry-run)
  set(pat_model_memory_lb "--procs 32768: the model engine would need about [0-9.]+ GiB \\(estimate: [0-9]+ KiB per rank, and [0-9]+ MiB for balancing's gathered boxes\\).*or --lb off")
  set(bad_model_resolve_fraction ${model_base} --model-resolve-fraction -0.5)
  set(pat_model_resolve_fraction "--model-resolve-fraction -0.5.*: give a finite number >= 0")
  set(bad_model_resolve_smpi --machine lens --procs 4 --width 16 --height 16 --k 2 --model-resolve-fraction 0.1)
  set(pat_model_resolve_smpi "--model-resolve-fraction is the model engine's; with --engine smpi")
  foreach(case engine payload_real trace cfg check output save_inputs inputs start_raster phase_log fattree
               run_option memory memory_lb resolve_fraction resolve_smpi)
    add_test(NAME sim_model_rejects_${case} COMMAND sh ${fail_script} "${pat_model_${case}}"
                                                    $<TARGET_FILE:radixk-sim> ${bad_model_${case}})
    set_tests_properties(sim_model_rejects_${case} PROPERTIES LABELS "sim;model" TIMEOUT 60
                         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endforeach()
  # Valid options pass the model engine's checks (--dry-run: nothing simulated).
  add_test(NAME sim_model_dry_run COMMAND $<TARGET_FILE:radixk-sim> ${model_base} --workload volume --dry-run
                                          --run-dir ${CMAKE_CURRENT_BINARY_DIR}/model-dry-run)
  set_tests_properties(sim_model_dry_run PROPERTIES LABELS "sim;model" TIMEOUT 60
                       PASS_REGULAR_EXPRESSION "engine model.*memory estimate \\(model engine\\): [0-9.]+ GiB.*dry run: options valid, nothing simulated")
  # The model's results against SMPI's on small runs (same fields, identical index-determined
  # counts, total_s within a loose factor).
  add_test(NAME sim_model_vs_smpi
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/model_vs_smpi.py --sim $<TARGET_FILE:radixk-sim>
                   --out ${CMAKE_CURRENT_BINARY_DIR}/model_vs_smpi)
  set_tests_properties(sim_model_vs_smpi PROPERTIES LABELS "sim;model;smpi" TIMEOUT 180)
endif()
# The aggregation over ranks shared by radixk-run (MPI reductions) and the model engine.
add_executable(test_frame_results test_frame_results.cpp)
target_include_directories(test_frame_results PRIVATE ${PROJECT_SOURCE_DIR}/sim)
target_link_libraries(test_frame_results PRIVATE radixk_core nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_frame_results DISCOVERY_TIMEOUT 60 PROPERTIES LABELS sim)
# radixk-sim's hints when smpirun fails (sim/smpi_failure.hpp).
add_executable(test_smpi_failure test_smpi_failure.cpp)
target_include_directories(test_smpi_failure PRIVATE ${PROJECT_SOURCE_DIR}/sim)
target_link_libraries(test_smpi_failure PRIVATE GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_smpi_failure DISCOVERY_TIMEOUT 60 PROPERTIES LABELS sim)
