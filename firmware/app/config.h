/* SS-411 firmware configuration: defaults, the copy in flash (with its CRC), and the
   quantities derived from it. */
#ifndef SS411_CONFIG_H
#define SS411_CONFIG_H

#include <stdint.h>

#include "ss411.h"

#define CONFIG_PAGE 0x7A00u      /* one 512-byte flash page */
#define PATCH_FIRST 0x7400u      /* patch area: 0x7400-0x79FF, three pages (code grew into 0x7000-0x73FF: the seam correction) */
#define PATCH_END 0x7A00u
#define CONFIG_MAGIC 0x5353u     /* "SS" */
#define CONFIG_VERSION 3        /* 2: the seam correction (ss_params_t.seam_px); 3: the unit's peak model (ss_params_t.peak) and sun_q8 */

#define MODE_ON_SYNC 0           /* measure only when SYNC arrives */
#define MODE_CONTINUOUS 1        /* measure back to back; SYNC restarts at once */

typedef struct {
    uint16_t magic;
    uint8_t version;
    uint8_t mode;
    uint16_t exposure_us;        /* 0: automatic */
    uint16_t exposure_max_us;    /* auto-exposure ceiling */
    uint16_t target_counts;      /* auto-exposure: brightest pixel above the dark level */
    uint16_t min_counts;         /* below this the image is too dark for a fix */
    ss_params_t algo;
    /* the stray-light rule's sun line (ss_assign_stray): ADC counts per us of exposure in
       the 5 pixels around a line's peak at normal incidence, x 256 (SS_SUN_Q8_DEFAULT) */
    uint16_t sun_q8;
    uint16_t crc;                /* CRC-16/MCRF4XX of the bytes before it */
} fw_config_t;

extern __xdata fw_config_t cfg;
extern __xdata ss_derived_t derived;
extern __xdata uint8_t cfg_source;      /* 0 defaults, 1 flash */

void config_defaults(void);
/* Loads the flash copy when its magic, version and CRC check out; else defaults. */
void config_load(void);
/* Erases the page and writes the configuration; returns 1 when the read-back matches. */
uint8_t config_save(void);
/* Derives, then seals (below). */
void config_apply(void);
/* Takes the CRC of the configuration (cfg.crc) and of the derived quantities; every
   change of cfg ends with it. */
void config_seal(void);
/* 1 when both CRCs check out; else counts it (config_errors), reloads from flash (or the
   defaults) and returns 0. */
uint8_t config_check(void);
extern __xdata uint8_t config_errors;

/* CRC-16/MCRF4XX by CRC0 (hal.c) over XRAM or code. */
uint16_t crc16_xram(const __xdata uint8_t *p, uint16_t n);
uint16_t crc16_flash(uint16_t addr, uint16_t n);

#endif
