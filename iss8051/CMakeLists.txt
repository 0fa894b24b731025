# The simulator's lower layers and its command line (docs/ARCHITECTURE.md):
#   core   the CIP-51: cycles, scheduler, SFR bus, interrupts, the executor, device tables
#   io     images (Intel HEX, binary) and SDCC's symbol files
#   audit  disassembler, trace, profiler, RAM audit, stages, budgets, VCD writer
#   app    the iss8051 command: one function per subcommand, the runner
add_library(iss8051_core STATIC
  core/cpu.cpp core/device.cpp core/interrupts.cpp core/scheduler.cpp core/sfr_bus.cpp)
target_include_directories(iss8051_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_library(iss8051_io STATIC
  io/image_loader.cpp io/image_writer.cpp io/sdcc_cdb.cpp io/sdcc_map.cpp io/sdcc_mem.cpp io/sdcc_noi.cpp
  io/sdcc_rst.cpp io/symbols.cpp io/utf8.cpp)
target_link_libraries(iss8051_io PUBLIC iss8051_core fmt::fmt)

add_library(iss8051_audit STATIC
  audit/budget.cpp audit/coverage.cpp audit/disasm.cpp audit/profiler.cpp audit/ram_audit.cpp audit/stages.cpp
  audit/trace.cpp audit/vcd.cpp)
target_link_libraries(iss8051_audit PUBLIC iss8051_io nlohmann_json::nlohmann_json fmt::fmt)

add_library(iss8051_app STATIC
  app/campaign.cpp app/ci_outputs.cpp app/cmd_batch.cpp app/cmd_debug.cpp app/debug_monitor.cpp app/debug_session.cpp app/sdcdb_server.cpp app/cmd_disasm.cpp app/cmd_frames.cpp
  app/cmd_run.cpp app/cmd_s51.cpp app/compare.cpp app/guarded.cpp app/inject.cpp app/junit.cpp app/plot.cpp
  app/progress.cpp
  app/report.cpp app/run_audits.cpp app/runner.cpp)
target_link_libraries(iss8051_app PUBLIC iss8051_ss411 CLI11::CLI11)
target_compile_definitions(iss8051_app PRIVATE ISS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(iss8051_app PUBLIC ISS8051_VERSION="${PROJECT_VERSION}")
# --junit writes its XML with tinyxml2 (Debian libtinyxml2-dev); optional: without it the
# option says it is unavailable.
find_package(tinyxml2 CONFIG QUIET)
if(tinyxml2_FOUND)
  target_link_libraries(iss8051_app PRIVATE tinyxml2::tinyxml2)
  target_compile_definitions(iss8051_app PRIVATE ISS8051_HAVE_TINYXML2=1)
else()
  message(STATUS "tinyxml2 not found: iss8051 run --junit will be unavailable (apt install libtinyxml2-dev)")
endif()
# Campaign files (iss8051 batch) are TOML, read with toml++ (Debian libtomlplusplus-dev); optional.
find_package(tomlplusplus CONFIG QUIET)
if(tomlplusplus_FOUND)
  target_link_libraries(iss8051_app PRIVATE tomlplusplus::tomlplusplus)
  target_compile_definitions(iss8051_app PRIVATE ISS8051_HAVE_TOMLPP=1)
else()
  message(STATUS "toml++ not found: iss8051 batch will be unavailable (apt install libtomlplusplus-dev)")
endif()

# Everything the simulator is, for the tools and tests that embed it.
add_library(iss8051_sim INTERFACE)
target_link_libraries(iss8051_sim INTERFACE iss8051_app)

add_executable(iss8051 app/main.cpp)
target_link_libraries(iss8051 PRIVATE iss8051_app)
install(TARGETS iss8051 RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The ucsim stand-in `s51` (docs/UCSIM_COMPAT.md): a wrapper script running `iss8051 s51`,
# in a folder that is not on PATH (build: <build>/libexec/iss8051/s51; installed:
# PREFIX/libexec/iss8051/s51), for `make ... EMU=<it>` in SDCC's regression suite.
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/libexec/iss8051/s51
     CONTENT "#!/bin/sh\n# iss8051 as ucsim's s51 (docs/UCSIM_COMPAT.md)\nexec \"$<TARGET_FILE:iss8051>\" s51 \"$@\"\n"
     FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
install(PROGRAMS ${CMAKE_CURRENT_SOURCE_DIR}/app/s51.sh DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/iss8051 RENAME s51)
