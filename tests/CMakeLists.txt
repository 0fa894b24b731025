# The test suite, mirroring the source folders: tests/core, io, audit, f41x, ss411, app,
# the firmware runs (tests/firmware) and the ucsim differential test (tests/diff).
# The unit tests assemble and compile their 8051 programs with SDCC at run time
# (tests/support/asm.h), so the suite needs SDCC even when the firmware is not built.
include(GoogleTest)
find_program(SDCC sdcc)
find_program(SDAS8051 sdas8051)
find_program(SDLD sdld)
if(NOT SDCC OR NOT SDAS8051 OR NOT SDLD)
  message(FATAL_ERROR "the tests assemble 8051 programs with SDCC 4.2 (sdcc, sdas8051, sdld): install it "
                      "(scripts/setup.sh) or configure with -DBUILD_TESTING=OFF")
endif()

set(UNIT_TESTS
  core/cpu_exec_test.cpp core/device_test.cpp core/interrupts_test.cpp core/predecode_test.cpp core/scheduler_test.cpp
  io/image_loader_test.cpp io/symbols_test.cpp io/utf8_test.cpp
  audit/budget_test.cpp audit/disasm_test.cpp audit/profiler_test.cpp audit/ram_audit_test.cpp
  audit/stages_test.cpp audit/vcd_test.cpp audit/coverage_test.cpp
  f41x/adc0_test.cpp f41x/clocks_test.cpp f41x/comparators_test.cpp f41x/crc0_test.cpp f41x/ext_osc_test.cpp f41x/rtc0_test.cpp f41x/family_test.cpp f41x/flash_test.cpp f41x/pca0_test.cpp
  f41x/ports_test.cpp f41x/reset_test.cpp f41x/smbus0_arb_test.cpp f41x/smbus0_slave_test.cpp f41x/smbus0_test.cpp f41x/spi0_slave_test.cpp f41x/spi0_test.cpp f41x/timers_test.cpp f41x/uart0_test.cpp
  f41x/sfr_claims_test.cpp f41x/idacs_test.cpp f41x/regulator_test.cpp
  parts/eeprom24_test.cpp parts/eeprom25_test.cpp
  ss411/detector_test.cpp ss411/frames_test.cpp ss411/nsp_host_test.cpp ss411/nsp_test.cpp
  ss411/optics_test.cpp ss411/rig_test.cpp ss411/sensor_board_test.cpp
  app/inject_test.cpp app/junit_test.cpp app/runner_test.cpp app/s51_test.cpp
  firmware/ss411_assign_test.cpp)
if(ISS8051_BUILD_FIRMWARE)
  list(APPEND UNIT_TESTS firmware/fsmul_test.cpp firmware/ss411_firmware_test.cpp)
endif()
if(ISS8051_HAVE_CAL)
  list(APPEND UNIT_TESTS cal/calibration_test.cpp)
endif()
# firmware/float/fsmul.c is also the host build of the project's C float multiply.
add_executable(iss8051_tests ${UNIT_TESTS} support/asm.cpp ${PROJECT_SOURCE_DIR}/firmware/float/fsmul.c)
target_include_directories(iss8051_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(iss8051_tests PRIVATE iss8051_sim GTest::gtest GTest::gtest_main)
target_compile_definitions(iss8051_tests PRIVATE
  ISS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ISS_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(iss8051_tests iss8051)
gtest_discover_tests(iss8051_tests DISCOVERY_TIMEOUT 60)
if(ISS8051_HAVE_CAL)
  target_link_libraries(iss8051_tests PRIVATE ss411_calibration)
endif()

add_subdirectory(diff)


# Generated sources are what their generators make from the committed tables.
add_test(NAME opcode_table_current
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/gen_opcode_table.py --check)
add_test(NAME sfr_tables_current
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/gen_sfr_tables.py --check)
# The layers include only what is below them (docs/ARCHITECTURE.md).
# CI outputs (issue 14): coverage through genhtml, the report figures.
find_program(GENHTML genhtml)
find_program(DEBIAN_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)  # the one with matplotlib
if(GENHTML)
  add_test(NAME coverage_genhtml
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/audit/coverage_genhtml.py $<TARGET_FILE:iss8051>)
endif()
# An SDCC program keeping time with the smaRTClock alarm under iss8051 run --rtc-xtal.
add_test(NAME rtc_clock
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/f41x/rtc_clock_test.py $<TARGET_FILE:iss8051>
                 ${CMAKE_CURRENT_SOURCE_DIR}/f41x/programs/rtc_clock.c)
add_test(NAME debug_monitor
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/debug_monitor_test.py $<TARGET_FILE:iss8051>)
# Bus slaves end to end (issue 11): SDCC programs under iss8051 run answering the scripted
# board-side masters (tests/parts/e2e); i2c_busy: SMBus0 a master on the I2C master's bus.
foreach(c spi_slave i2c_slave i2c_busy)
  add_test(NAME bus_masters.${c}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/parts/bus_masters_test.py $<TARGET_FILE:iss8051> ${SDCC} ${c})
endforeach()
# sdcdb drives iss8051 debug --sdcdb-server on 127.0.0.1:9756 (the port sdcdb uses): one at a time.
add_test(NAME sdcdb_session
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/sdcdb_session_test.py $<TARGET_FILE:iss8051>
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(sdcdb_session PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE TIMEOUT 120)
# iss8051 s51 -Z (TCP console) and -k (serial over TCP), compared with /usr/bin/s51 when present.
add_test(NAME s51_tcp COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/s51_tcp_test.py $<TARGET_FILE:iss8051>)
set_tests_properties(s51_tcp PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
if(DEBIAN_PYTHON3)
  add_test(NAME plot_report COMMAND ${DEBIAN_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/plot_report_test.py ${PROJECT_SOURCE_DIR})
endif()
add_test(NAME layering
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py ${PROJECT_SOURCE_DIR})

if(ISS8051_BUILD_FIRMWARE)
  add_dependencies(iss8051_tests ss411_firmware)
  # The SS-411 firmware on the 800-frame regression set against the host reference.
  add_test(NAME ss411_regression
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_regression.py
                   --iss $<TARGET_FILE:iss8051> --ref $<TARGET_FILE:ss411_ref>
                   --image ${SS411_ASM_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  set_tests_properties(ss411_regression PROPERTIES TIMEOUT 900)
  # The same with the faithfully rounded multiply (asm/fsmulf.asm): still within 0.001 deg.
  add_test(NAME ss411_regression_faithful
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_regression.py
                   --iss $<TARGET_FILE:iss8051> --ref $<TARGET_FILE:ss411_ref>
                   --image ${SS411_FAITHFUL_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  set_tests_properties(ss411_regression_faithful PROPERTIES TIMEOUT 900)
  # The same with the project's C multiply (firmware/float/fsmul.c): its code depends on
  # SDCC's generated code (the carry flag after a 16-bit sum, __fsmul's call of its leaf
  # made one LJMP), so the whole C image is checked too, not only the routine in the rig.
  add_test(NAME ss411_regression_c
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_regression.py
                   --iss $<TARGET_FILE:iss8051> --ref $<TARGET_FILE:ss411_ref>
                   --image ${SS411_C_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  set_tests_properties(ss411_regression_c PROPERTIES TIMEOUT 900)
  # Stray light (issue 12 item 6), short sets generated at test time from a fixed seed:
  # the first 120 frames of seed 2026, glint (firmware and host reference agree; the
  # firmware fixes at least 95 %, none more than 1 deg off: 117 of 120 with 0.94 deg at
  # most, the rule before SS_STRAY_BRIGHT 108) and albedo (firmware and host reference
  # fix all within 1 deg: 0.23 deg at most). The 240-frame sets: scripts/stray_light.sh.
  set(_stray ${CMAKE_CURRENT_SOURCE_DIR}/firmware/stray_light.py --iss $<TARGET_FILE:iss8051>
             --ref $<TARGET_FILE:ss411_ref> --image ${SS411_ASM_IHX} --frames 120 --seed 2026 --agreement-deg 0.001)
  add_test(NAME ss411_stray_glint
           COMMAND ${Python3_EXECUTABLE} ${_stray} --glint 0.5 --min-valid-stray 0.95 --max-wrong-stray 0)
  add_test(NAME ss411_stray_albedo
           COMMAND ${Python3_EXECUTABLE} ${_stray} --albedo 0.3 --min-valid-all 1.0 --max-error-all 1.0)
  # Every firmware image (asm, C, library multiply; spinning) on 20 frames: no reset, every
  # reply a valid fix (the watchdog period must cover the slowest image's longest pass).
  add_test(NAME ss411_variants
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/variants_test.py $<TARGET_FILE:iss8051>
                   ${PROJECT_BINARY_DIR}/firmware ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  # The host reference with no fix to compare: no error figures, not a mean of 0.
  add_test(NAME ss411_ref_no_fix
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_ref_nofix_test.py $<TARGET_FILE:ss411_ref>
                   ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  # sdcdb on the five-module firmware on the board (port 9756: one at a time).
  add_test(NAME sdcdb_firmware
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/sdcdb_firmware_test.py $<TARGET_FILE:iss8051>
                   ${PROJECT_SOURCE_DIR} ${SS411_ASM_IHX} ${PROJECT_BINARY_DIR}/firmware/obj)
  set_tests_properties(sdcdb_firmware PROPERTIES SKIP_RETURN_CODE 77 RUN_SERIAL TRUE TIMEOUT 200)

  # CI outputs on the firmware: JUnit (valid XML, one case per limit and sun vector),
  # coverage of every source; campaigns: batch --jobs 2 and 3 shards merge identically.
  add_test(NAME ss411_ci_outputs
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/ci_outputs_firmware.py $<TARGET_FILE:iss8051>
                   ${SS411_ASM_IHX} ${PROJECT_SOURCE_DIR}/traces/regression_800.frames ${PROJECT_SOURCE_DIR})
  find_program(SLURMCTLD slurmctld PATHS /usr/sbin)
  if(SLURMCTLD)
    add_test(NAME slurm_campaign
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/slurm_campaign_test.sh $<TARGET_FILE:iss8051> ${SS411_ASM_IHX}
                     ${PROJECT_SOURCE_DIR}/traces/regression_800.frames ${PROJECT_SOURCE_DIR})
    # ports 16817/16818: one at a time
    set_tests_properties(slurm_campaign PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)
  endif()
  add_test(NAME debug_monitor_uart
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/debug_monitor_test.py $<TARGET_FILE:iss8051>
                   ${SS411_ASM_IHX} ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)
  add_test(NAME ss411_batch_merge
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/app/batch_test.py $<TARGET_FILE:iss8051>
                   ${SS411_ASM_IHX} ${PROJECT_SOURCE_DIR}/traces/regression_800.frames)

  # The firmware under injected faults and serial garbage (issue 16; tests/firmware/ss411_faults.py):
  # a short upset campaign, the PC upsets, stuck pins, brown-out, clock loss, corrupted
  # replies, random byte streams, the three serial bugs of docs/RELIABILITY.md.
  foreach(c upsets pc_upsets stuck_clk stuck_si brownout clkmul_loss uart_corrupt garbage known_bugs)
    add_test(NAME ss411_faults.${c}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/firmware/ss411_faults.py
                     --iss $<TARGET_FILE:iss8051> --fw ${SS411_ASM_IHX}
                     --campaign ${PROJECT_SOURCE_DIR}/scripts/upset_campaign.py ${c})
    set_tests_properties(ss411_faults.${c} PROPERTIES TIMEOUT 600)
  endforeach()

  # CI gate for the SS-411 firmware: 20 frames of the regression set against the committed
  # budget (firmware/ss411.budget.json). The run ends at its cycle limit (status 3, the
  # firmware loops forever); a broken budget gives status 6 and fails the test.
  add_test(NAME ss411_budget
           COMMAND ${Python3_EXECUTABLE} -c "import subprocess, sys; rc = subprocess.run(sys.argv[1:]).returncode; sys.exit(0 if rc in (0, 3) else 1)"
                   $<TARGET_FILE:iss8051> run ${SS411_ASM_IHX} --frames ${PROJECT_SOURCE_DIR}/traces/regression_800.frames
                   --frame-period 0.15 --max-cycles 147000000 --quiet
                   --budget ${PROJECT_SOURCE_DIR}/firmware/ss411.budget.json)
endif()

# The calibration campaign (docs/CALIBRATION.md), smaller: a 1-sigma unit on the
# misaligned default rig, noisy detector with its seam; 150 calibration and 40 validation
# points through the firmware, the fit, the upload over NSP, validation after a restart,
# the off-line reference on the validation images. Asserts the issue's targets.
if(ISS8051_HAVE_CAL AND ISS8051_BUILD_FIRMWARE)
  add_test(NAME cal_campaign
           COMMAND $<TARGET_FILE:ss411_cal> --iss $<TARGET_FILE:iss8051> --image ${SS411_ASM_IHX}
                   campaign --work ${PROJECT_BINARY_DIR}/cal-test --calibration 150 --validation 40
                   --check-calibration 0.04 --check-validation 0.03 --check-reference 0.001
                   --check-truth 0.04 --check-sigmas 3.5)
  set_tests_properties(cal_campaign PROPERTIES TIMEOUT 300)
endif()
# ... and a unit with 1.3 px lines (slit 52 um instead of 135: docs/CALIBRATION.md "Line
# shape"): the nominal peak model fails the firmware's residual check on every frame; the
# unit's shape fitted from its calibration images, uploaded with the constants, holds the
# targets (measured 0.020 / 0.021 / 0.030 deg, off-line 0.00002).
if(ISS8051_HAVE_CAL AND ISS8051_BUILD_FIRMWARE)
  add_test(NAME cal_campaign_narrow_lines
           COMMAND $<TARGET_FILE:ss411_cal> --iss $<TARGET_FILE:iss8051> --image ${SS411_ASM_IHX}
                   campaign --work ${PROJECT_BINARY_DIR}/cal-test-narrow --calibration 150 --validation 40 --slit-width 52
                   --check-calibration 0.04 --check-validation 0.04 --check-reference 0.001 --check-truth 0.05)
  set_tests_properties(cal_campaign_narrow_lines PROPERTIES TIMEOUT 300)
endif()
# ... and on frames made elsewhere (no rig: truth vectors only, the five sensor parameters).
if(ISS8051_HAVE_CAL AND ISS8051_BUILD_FIRMWARE)
  set(_cal_ext ${PROJECT_BINARY_DIR}/cal-test-ext)
  add_test(NAME cal_campaign_external_frames
           COMMAND sh -c "mkdir -p ${_cal_ext} && $<TARGET_FILE:iss8051> frames generate --random 100 --perturb 1 --seed 77 --fov 68 --out ${_cal_ext}/c.frames >/dev/null && $<TARGET_FILE:iss8051> frames generate --random 30 --perturb 1 --seed 77 --fov 68 --out ${_cal_ext}/v.frames >/dev/null && $<TARGET_FILE:ss411_cal> --iss $<TARGET_FILE:iss8051> --image ${SS411_ASM_IHX} campaign --work ${_cal_ext} --calibration-frames ${_cal_ext}/c.frames --validation-frames ${_cal_ext}/v.frames --check-calibration 0.06 --check-validation 0.06 --check-reference 0.001")
  set_tests_properties(cal_campaign_external_frames PROPERTIES TIMEOUT 300)
endif()

# Inputs that once crashed, hung or were silently accepted (issue #16), one test each
# (tests/fuzz-regressions/check.py holds the cases and what each must do now).
set(FUZZ_REGRESSION_CASES
  sym_regex_mem sym_regex_map sym_regex_rst sym_optional_mem sym_nonutf8_name simif_nonutf8
  budget_number_overflow budget_underflow_zero ljmp_above_flash)
set(FUZZ_REGRESSION_FIRMWARE_CASES
  nsp_every_tiny_period nsp_perframe_offset_huge nsp_every_4e11s nsp_at_huge_time nsp_timeout_huge
  nsp_every_huge_period nsp_unknown_command nsp_empty nsp_directory frame_period_zero frame_period_inf frame_period_huge
  frames_huge_irradiance)
foreach(c ${FUZZ_REGRESSION_CASES})
  add_test(NAME fuzz_regression.${c}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz-regressions/check.py
                   --iss $<TARGET_FILE:iss8051> ${c})
endforeach()
if(ISS8051_BUILD_FIRMWARE)
  foreach(c ${FUZZ_REGRESSION_FIRMWARE_CASES})
    add_test(NAME fuzz_regression.${c}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz-regressions/check.py
                     --iss $<TARGET_FILE:iss8051> --fw ${SS411_ASM_IHX} ${c})
  endforeach()
endif()
