# experiments: the paper's studies as commands (Python, see experiments/README.md).
# Only the sweep runner's resume logic is tested here; it needs no simulation
# (a fake radixk-sim stands in) and takes a few seconds.
add_test(NAME experiments.sweep_resume
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_sweep_resume.py)
set_tests_properties(experiments.sweep_resume PROPERTIES LABELS "experiments" TIMEOUT 60)

# No committed file names a machine's folders (absolute paths under the
# work, home, root, temporary folders; a short allowlist with reasons). ~1 s.
add_test(NAME experiments.no_absolute_paths
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_no_absolute_paths.py)
set_tests_properties(experiments.no_absolute_paths PROPERTIES LABELS "experiments" TIMEOUT 60)

# Before a study starts: a missing or unbuilt simulator, a missing Python
# module, an unwritable folder are one error, nothing recorded (also from a
# copy of the repository elsewhere, and through scripts/study.sh); failures of
# the runner itself are not recorded; a rerun names the failures it skips.
# A fake radixk-sim stands in. ~5-10 s.
add_test(NAME experiments.study_errors
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_study_errors.py)
set_tests_properties(experiments.study_errors PROPERTIES LABELS "experiments" TIMEOUT 120)

# A sweep of part of a study's grid leaves the whole grid's report (unless it
# ran points outside it); --report-only with the part's options draws the part.
# A fake radixk-sim stands in. ~5 s.
add_test(NAME experiments.subset_report
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_subset_report.py)
set_tests_properties(experiments.subset_report PROPERTIES LABELS "experiments" TIMEOUT 120)

# validate_model.py (issue 13, item 3): a fake radixk-sim with known times per
# engine checks the report's numbers (errors, percentiles, best k per cell,
# SMPI's gap, balancing decisions, PASS/FAIL), --smpi-records and the errors
# before a run; ~5-40 s. Given a radixk-sim with --engine model as argument
# the test also runs the real slice (lens p = 8, k 2 and 8, 4 MP, lb off/on,
# both engines; seconds).
if(RADIXK_BUILD_SMPI)
  set(_validate_sim $<TARGET_FILE:radixk-sim>)
else()
  set(_validate_sim)
endif()
add_test(NAME experiments.validate_model
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_validate_model.py ${_validate_sim})
set_tests_properties(experiments.validate_model PROPERTIES LABELS "experiments" TIMEOUT 180)

# sim/bench/engine_speed.py (issue 13, item 4): a fake radixk-sim checks the
# records (wall, CPU, peak memory, load, commit, command), the markdown table
# and targets, the rerun, the errors, and --table1 through the sweep runner
# and through ktune.py --engine model. ~10-25 s.
add_test(NAME experiments.engine_speed
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_engine_speed.py)
set_tests_properties(experiments.engine_speed PROPERTIES LABELS "experiments" TIMEOUT 180)

# Study 2 (autotune.py): a fake radixk-sim with a known optimum checks the
# written table and the pruning; then the real radixk-sim runs --k auto with
# the written --ktable at p = 8 and 16 on lens (~0.2 s each). ~10-20 s.
# Without the SMPI build only the fake-simulator part runs.
if(RADIXK_BUILD_SMPI)
  set(_autotune_sim $<TARGET_FILE:radixk-sim>)
else()
  set(_autotune_sim)
endif()
add_test(NAME experiments.autotune
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_autotune.py ${_autotune_sim})
set_tests_properties(experiments.autotune PROPERTIES LABELS "experiments" TIMEOUT 120)

# The Slurm backend (--backend slurm) end to end against a real single-node
# Slurm that the test starts from Debian's slurm-wlm and munge in a temporary
# folder (free ports, own munge key; stopped at the end, also on failure):
# records equal a local run's, a task cancelled mid-way is resubmitted and
# finished. Fails (does not skip) when slurm-wlm or munge is missing
# (scripts/setup.sh installs them). ~10-30 s.
add_test(NAME experiments.slurm
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_slurm.py ${_autotune_sim})
set_tests_properties(experiments.slurm PROPERTIES LABELS "experiments;slurm" TIMEOUT 300)

# Study 3's interlacing arm: point keys, the arm's report table and plot from
# made-up records (no simulation); ~2 s.
add_test(NAME experiments.loadbalance_arms
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_loadbalance_arms.py)
set_tests_properties(experiments.loadbalance_arms PROPERTIES LABELS "experiments" TIMEOUT 60)

# The placement study (placement.py): the machine file's default, the dry-run
# checks (refused, same rank-to-node map, stored), the points, and a run with
# a fake radixk-sim whose times move the target k. ~5-20 s.
add_test(NAME experiments.placement
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_placement.py)
set_tests_properties(experiments.placement PROPERTIES LABELS "experiments" TIMEOUT 120)

# The before/after report (node_report.py) over made-up records: only what is
# in both is compared, the counts against Table 1, every machine shown. ~1 s.
add_test(NAME experiments.node_report
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_node_report.py)
set_tests_properties(experiments.node_report PROPERTIES LABELS "experiments" TIMEOUT 60)

# confirm.py (issue 13, item 6): from hand-written model and SMPI results, the plan (which
# cells' best two k are close enough to run with SMPI), the per-placement comparison, Table 1
# in full, and its errors before anything runs. No simulator. ~2 s.
add_test(NAME experiments.confirm
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_confirm.py)
set_tests_properties(experiments.confirm PROPERTIES LABELS "experiments" TIMEOUT 60)

# Study 4 (timeline.py) with a fake radixk-sim: the phase log beside the report is its record's
# own, also after a point runs again. ~3 s.
add_test(NAME experiments.timeline
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_timeline.py)
set_tests_properties(experiments.timeline PROPERTIES LABELS "experiments" TIMEOUT 60)
