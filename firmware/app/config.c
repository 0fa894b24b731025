#include "config.h"

#include <string.h>

#include "hal.h"

__xdata fw_config_t cfg;
__xdata ss_derived_t derived;
__xdata uint8_t cfg_source;
static __xdata uint16_t derived_crc;
__xdata uint8_t config_errors;

/* crc16_xram and crc16_flash: CRC0 (hal.c). */

void config_defaults(void)
{
    cfg.magic = CONFIG_MAGIC;
    cfg.version = CONFIG_VERSION;
    cfg.mode = MODE_CONTINUOUS;
    cfg.exposure_us = 0;
    cfg.exposure_max_us = 20000;
    cfg.target_counts = 2400;
    cfg.min_counts = 300;
    ss_default_params(&cfg.algo);
    cfg.sun_q8 = SS_SUN_Q8_DEFAULT;
    cfg.crc = 0;
}

void config_apply(void)
{
    ss_derive(&cfg.algo, &derived);
    config_seal();
}

/* The RAM copy carries its CRC at all times (cfg.crc, as in flash), and so do the
   quantities derived from it. */
void config_seal(void)
{
    cfg.crc = crc16_xram((const __xdata uint8_t *)&cfg, sizeof(fw_config_t) - 2);
    derived_crc = crc16_xram((const __xdata uint8_t *)&derived, sizeof(derived));
}

uint8_t config_check(void)
{
    if (crc16_xram((const __xdata uint8_t *)&cfg, sizeof(fw_config_t) - 2) == cfg.crc &&
        crc16_xram((const __xdata uint8_t *)&derived, sizeof(derived)) == derived_crc)
        return 1;
    config_errors++;
    config_load();
    return 0;
}

void config_load(void)
{
    memcpy(&cfg, (const __code void *)CONFIG_PAGE, sizeof(fw_config_t));
    cfg_source = 1;
    if (crc16_xram((const __xdata uint8_t *)&cfg, sizeof(fw_config_t) - 2) != cfg.crc || cfg.magic != CONFIG_MAGIC ||
        cfg.version != CONFIG_VERSION) {
        config_defaults();
        cfg_source = 0;
    }
    config_apply();
}

uint8_t config_save(void)
{
    const uint16_t n = sizeof(fw_config_t) - 2;
    config_seal();
    flash_key = 0xA5;
    flash_erase_page(CONFIG_PAGE);
    flash_write(CONFIG_PAGE, (const __xdata uint8_t *)&cfg, sizeof(fw_config_t));
    flash_key = 0;
    return crc16_flash(CONFIG_PAGE, n) == cfg.crc;
}
