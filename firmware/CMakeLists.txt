# The SS-411 firmware (SDCC) and its off-line reference (host compiler).

set(SS411_ALGO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/algo)
# The rational peak model's coefficients come from the fitting tool (firmware/fit).
set(SS411_ALGO_INCLUDES ${SS411_ALGO_DIR})
if(NOT EXISTS ${SS411_ALGO_DIR}/peak_model_coeffs.h)
  list(APPEND SS411_ALGO_INCLUDES ${PROJECT_BINARY_DIR}/fw_provisional)
endif()

add_subdirectory(host)

if(ISS8051_BUILD_FIRMWARE)
# ---- The firmware images (SDCC 4.2, medium model: firmware/README.md) -------------
#   ss411_asm.ihx   with the hand-written float multiply (asm/fsmul.asm)
#   ss411_faithful.ihx  with the faithfully rounded hand-written multiply (asm/fsmulf.asm)
#   ss411_c.ihx     with the project's C float multiply (firmware/float/fsmul.c)
#   ss411_lib.ihx   with SDCC's library multiply (the paper's "C library" row)
#   ss411_spin.ihx  as ss411_asm.ihx, but spinning instead of PCON idle between
#                   measurements (the main job's before/after comparison)
# Code must stay below the patch area (0x7400, docs/ICD.md); --code-size makes the
# linker check it. Each image comes with its .map/.mem/.rst/.cdb/.noi next to it.
set(SS411_SDCC_FLAGS -mmcs51 --model-medium --std-c99 --opt-code-speed --debug)
set(SS411_LINK_FLAGS --code-size 0x7400 --iram-size 256 --xram-size 2048)
set(SS411_SOURCES algo/ss411.c app/main.c app/hal.c app/protocol.c app/config.c)
set(SS411_HEADERS algo/ss411.h algo/peak_model_coeffs.h app/hal.h app/protocol.h app/config.h)
set(SS411_OBJ_DIR ${CMAKE_CURRENT_BINARY_DIR}/obj)
file(MAKE_DIRECTORY ${SS411_OBJ_DIR})
set(SS411_RELS)
set(hdr_deps)
foreach(h ${SS411_HEADERS})
  list(APPEND hdr_deps ${CMAKE_CURRENT_SOURCE_DIR}/${h})
endforeach()
foreach(src ${SS411_SOURCES})
  get_filename_component(base ${src} NAME_WE)
  set(rel ${SS411_OBJ_DIR}/${base}.rel)
  set(extra)
  if(base STREQUAL "ss411")
    # Fewer long-lived temporaries, so fewer spill locations in internal RAM (SDCC
    # keeps the spills of non-reentrant functions in DSEG, never overlaid). Induction
    # variables are on for ss_nlsq_iterate and ss_lu_solve only (ss411.c turns them off
    # elsewhere by #pragma): 370 B less flash there, no more clocks; with them in all of
    # the file sdcdb 4.2 mis-steps the firmware (firmware/README.md, "Stray light").
    set(extra --nogcse)
  endif()
  add_custom_command(
    OUTPUT ${rel}
    COMMAND ${SDCC} ${SS411_SDCC_FLAGS} ${extra} -I${CMAKE_CURRENT_SOURCE_DIR}/algo -I${CMAKE_CURRENT_SOURCE_DIR}/app
            -c -o ${rel} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${hdr_deps}
    WORKING_DIRECTORY ${SS411_OBJ_DIR}
    COMMENT "SDCC: ${src}"
    VERBATIM)
  list(APPEND SS411_RELS ${rel})
endforeach()
# main.c once more without the PCON idle between measurements (the spinning main loop
# of before, for the frames-per-host-second comparison of the main job).
set(MAIN_SPIN_REL ${SS411_OBJ_DIR}/main_spin.rel)
add_custom_command(
  OUTPUT ${MAIN_SPIN_REL}
  COMMAND ${SDCC} ${SS411_SDCC_FLAGS} -DSS411_NO_IDLE -I${CMAKE_CURRENT_SOURCE_DIR}/algo -I${CMAKE_CURRENT_SOURCE_DIR}/app
          -c -o ${MAIN_SPIN_REL} ${CMAKE_CURRENT_SOURCE_DIR}/app/main.c
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/app/main.c ${hdr_deps}
  WORKING_DIRECTORY ${SS411_OBJ_DIR}
  COMMENT "SDCC: app/main.c (no idle)"
  VERBATIM)
# main.rel first: SDCC takes the first object's name for the image and wants main there.
# The two hand-written multiplies (asm/fsmul.asm, asm/fsmulf.asm: FSMUL_ASM_REL, FSMULF_ASM_REL).
foreach(name fsmul fsmulf)
  string(TOUPPER ${name} up)
  set(${up}_ASM_REL ${SS411_OBJ_DIR}/${name}_asm.rel)
  add_custom_command(
    OUTPUT ${${up}_ASM_REL}
    COMMAND ${CMAKE_COMMAND} -E copy ${PROJECT_SOURCE_DIR}/asm/${name}.asm ${SS411_OBJ_DIR}/${name}_asm.asm
    COMMAND ${SDAS8051} -plosgff ${SS411_OBJ_DIR}/${name}_asm.rel ${SS411_OBJ_DIR}/${name}_asm.asm
    DEPENDS ${PROJECT_SOURCE_DIR}/asm/${name}.asm
    WORKING_DIRECTORY ${SS411_OBJ_DIR}
    COMMENT "sdas8051: asm/${name}.asm"
    VERBATIM)
endforeach()
# fsmul.c's own flags: float/fsmul.flags (one place, the tests' rig reads it too).
set(FSMUL_C_FLAGS_FILE ${CMAKE_CURRENT_SOURCE_DIR}/float/fsmul.flags)
file(STRINGS ${FSMUL_C_FLAGS_FILE} FSMUL_C_FLAGS REGEX "^[^#]")
list(JOIN FSMUL_C_FLAGS " " FSMUL_C_FLAGS)
separate_arguments(FSMUL_C_FLAGS UNIX_COMMAND "${FSMUL_C_FLAGS}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FSMUL_C_FLAGS_FILE})
# Not --debug: its line markers between the LCALL and the RET keep SDCC's peephole from
# making __fsmul's call of its leaf one LJMP, which fsmul.c depends on (as the asm
# objects, the module then has no C source lines in the .cdb).
set(FSMUL_C_SDCC_FLAGS ${SS411_SDCC_FLAGS})
list(REMOVE_ITEM FSMUL_C_SDCC_FLAGS --debug)
set(FSMUL_C_REL ${SS411_OBJ_DIR}/fsmul_c.rel)
add_custom_command(
  OUTPUT ${FSMUL_C_REL}
  COMMAND ${SDCC} ${FSMUL_C_SDCC_FLAGS} ${FSMUL_C_FLAGS} -c -o ${FSMUL_C_REL} ${CMAKE_CURRENT_SOURCE_DIR}/float/fsmul.c
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/float/fsmul.c ${FSMUL_C_FLAGS_FILE}
  WORKING_DIRECTORY ${SS411_OBJ_DIR}
  COMMENT "SDCC: float/fsmul.c"
  VERBATIM)
set(SS411_IMAGES)
foreach(variant asm c lib spin faithful)
  set(dir ${CMAKE_CURRENT_BINARY_DIR}/${variant})
  file(MAKE_DIRECTORY ${dir})
  set(ihx ${dir}/ss411_${variant}.ihx)
  if(variant STREQUAL "asm" OR variant STREQUAL "spin")
    set(fsmul ${FSMUL_ASM_REL})
  elseif(variant STREQUAL "faithful")
    set(fsmul ${FSMULF_ASM_REL})
  elseif(variant STREQUAL "c")
    set(fsmul ${FSMUL_C_REL})
  else()
    set(fsmul)  # SDCC's own library routine
  endif()
  list(GET SS411_RELS 1 main_rel)
  set(others ${SS411_RELS})
  list(REMOVE_ITEM others ${main_rel})
  if(variant STREQUAL "spin")
    set(main_rel ${MAIN_SPIN_REL})
  endif()
  add_custom_command(
    OUTPUT ${ihx}
    COMMAND ${SDCC} ${SS411_SDCC_FLAGS} ${SS411_LINK_FLAGS} -o ${ihx} ${main_rel} ${others} ${fsmul}
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/size_report.py ${ihx}
    DEPENDS ${SS411_RELS} ${main_rel} ${fsmul} ${CMAKE_CURRENT_SOURCE_DIR}/size_report.py
    WORKING_DIRECTORY ${dir}
    COMMENT "SDCC: linking ss411_${variant}.ihx"
    VERBATIM)
  list(APPEND SS411_IMAGES ${ihx})
endforeach()
add_custom_target(ss411_firmware ALL DEPENDS ${SS411_IMAGES})
set(SS411_ASM_IHX ${CMAKE_CURRENT_BINARY_DIR}/asm/ss411_asm.ihx PARENT_SCOPE)
set(SS411_C_IHX ${CMAKE_CURRENT_BINARY_DIR}/c/ss411_c.ihx PARENT_SCOPE)
set(SS411_LIB_IHX ${CMAKE_CURRENT_BINARY_DIR}/lib/ss411_lib.ihx PARENT_SCOPE)
set(SS411_FAITHFUL_IHX ${CMAKE_CURRENT_BINARY_DIR}/faithful/ss411_faithful.ihx PARENT_SCOPE)
endif()

# Off-line fitting of the rational peak model (eq. 18) to the board's simulated line.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fit/CMakeLists.txt)
  add_subdirectory(fit)
endif()
