#include "protocol.h"

#include <stddef.h>
#include <string.h>

#include <C8051F410.h>

#include "config.h"
#include "hal.h"

__xdata sun_report_t report;
volatile uint8_t sync_pending;
__xdata uint16_t frame_counter;

/* Counters reported in TELEMETRY (docs/ICD.md); the receiver counts bad CRCs and
   short frames (hal.c). */
static __xdata uint16_t rx_frames, not_for_us, nacks;
static __xdata uint8_t last_src, crc_src;
__xdata uint16_t check_errors;
__xdata uint8_t crc_requests;
static __xdata uint16_t report_crc;

/* Reply: header, data, CRC (CRC0, bit-reversed: CRC-16/MCRF4XX), SLIP-escaped on the fly.
   Nothing else uses CRC0 while a reply is built. */

/* One byte on the wire, SLIP-escaped. */
static void tx_raw_escaped(uint8_t c)
{
    if (c == 0xC0) {
        uart_put(0xDB);
        uart_put(0xDC);
    } else if (c == 0xDB) {
        uart_put(0xDB);
        uart_put(0xDD);
    } else {
        uart_put(c);
    }
}

/* A packet byte: counted in the CRC, then sent. */
static void tx_byte(uint8_t c)
{
    CRC0FLIP = c;
    CRC0IN = CRC0FLIP;
    tx_raw_escaped(c);
}

static void reply_begin(uint8_t code, uint8_t ack)
{
    stage_begin(STAGE_PACKET);
    crc0_set(0xFFFF);
    uart_put(0xC0);
    tx_byte(last_src);
    tx_byte(NSP_ADDR);
    tx_byte(0x80 | (ack ? 0x20 : 0) | (code & 0x1F));
    if (!ack) nacks++;
}

static void reply_data(const __xdata uint8_t *p, uint8_t n)
{
    while (n--) tx_byte(*p++);
}

static void reply_u8(uint8_t v) { tx_byte(v); }
static void reply_u16(uint16_t v)
{
    tx_byte(v & 0xFF);
    tx_byte(v >> 8);
}

static void reply_end(void)
{
    uint16_t crc = crc0_reflect(crc0_get());
    tx_raw_escaped(crc & 0xFF);
    tx_raw_escaped(crc >> 8);
    uart_put(0xC0);
    stage_end(STAGE_PACKET);
}

static void nack(uint8_t code, uint8_t reason)
{
    reply_begin(code, 0);
    reply_u8(reason);
    reply_end();
}

static void ack_empty(uint8_t code)
{
    reply_begin(code, 1);
    reply_end();
}

/* NACK reasons (docs/ICD.md) */
#define NACK_UNKNOWN 1
#define NACK_LENGTH 2
#define NACK_VALUE 3
#define NACK_CRC 4
#define NACK_ADDRESS 5
#define NACK_FLASH 6

static uint16_t get_u16(const __xdata uint8_t *p) { return (uint16_t)p[0] | (uint16_t)p[1] << 8; }
/* The bits of an f32 of an APP_COMMAND at offset off of its data (nsp_poll passes d =
   rx_buf + 3), read where it lies in the receive buffer, at a fixed address: no copy
   (every XRAM temporary counts against the budget), no pointer arithmetic, and range
   checks as integer compares, not float library calls (code). IEEE singles of one sign
   order as their bits: x - lo >= n (unsigned) rejects all but [lo, lo + n), NaNs and
   the other sign included. */
#define CMD_U32(off) (*(const __xdata uint32_t *)(rx_buf + 3 + (off)))
#define F32_ONE 0x3F800000ul
#define F32_INF 0x7F800000ul

static const __code char ident[] = "SS-411 iss8051 firmware 1.0";

static void cmd_app_telemetry(const __xdata uint8_t *d, uint8_t n)
{
    if (n != 1) {
        nack(0x07, NACK_LENGTH);
        return;
    }
    switch (d[0]) {
    case 1: /* CONFIG */
        reply_begin(0x07, 1);
        reply_u8(1);
        reply_u16(cfg.exposure_us);
        reply_u8(cfg.mode);
        reply_u8(cfg.algo.peak_pct);
        reply_u8(cfg.algo.dip_pct);
        reply_u8(cfg.algo.max_iter);
        reply_data((const __xdata uint8_t *)&cfg.algo.tol_px, 4);
        reply_u16(cfg.exposure_max_us);
        reply_u8(cfg_source);
        reply_end();
        break;
    case 2: /* HEALTH */
        reply_begin(0x07, 1);
        reply_u8(2);
        reply_u16((uint16_t)hal_temperature());
        reply_u16(rx_errors);
        reply_u16(rx_bad_crc);
        reply_u16(rx_too_short);
        reply_u16(RSTSRC);
        reply_u16(check_errors + config_errors);
        reply_end();
        break;
    case 3: /* SENSOR: h rho_x rho_y psi phi n pitch d_x d_y seam_px */
        reply_begin(0x07, 1);
        reply_u8(3);
        reply_data((const __xdata uint8_t *)&cfg.algo.h, 40);
        reply_end();
        break;
    case 4: /* PEAK_MODEL: e c4 c5 f k umax2 umax c1 c2 (ss_peak_t) */
        reply_begin(0x07, 1);
        reply_u8(4);
        reply_data((const __xdata uint8_t *)&cfg.algo.peak, sizeof(ss_peak_t));
        reply_end();
        break;
    default:
        nack(0x07, NACK_VALUE);
    }
}

static void cmd_app_command(__xdata uint8_t *d, uint8_t n)
{
    uint8_t ok = 1;
    uint16_t v;
    if (n < 1) {
        nack(0x08, NACK_LENGTH);
        return;
    }
    /* a change is made to a configuration that checks out, and sealed again after it */
    config_check();
    switch (d[0]) {
    case 1: /* EXPOSURE u16 us, 0 = automatic: checked before it is stored */
        if (n != 3) goto bad_length;
        v = get_u16(d + 1);
        if (v && (v < EXPOSURE_MIN_US || v > EXPOSURE_MAX_US)) goto bad_value;
        cfg.exposure_us = v;
        break;
    case 2: /* MODE u8 */
        if (n != 2) goto bad_length;
        if (d[1] > MODE_CONTINUOUS) goto bad_value;
        cfg.mode = d[1];
        break;
    case 3: /* THRESHOLD peak_pct u8, dip_pct u8 */
        if (n != 3) goto bad_length;
        if (d[1] < 1 || d[1] > 99 || d[2] < 1 || d[2] > 99) goto bad_value;
        cfg.algo.peak_pct = d[1];
        cfg.algo.dip_pct = d[2];
        break;
    case 4: /* SAVE_CONFIG */
        if (n != 1) goto bad_length;
        ok = config_save();
        if (!ok) {
            nack(0x08, NACK_FLASH);
            return;
        }
        break;
    case 5: /* SOLVER max_iter u8, tol_px f32 */
        if (n != 6) goto bad_length;
        if (d[1] < 1 || CMD_U32(2) - 1u >= F32_ONE - 1u) goto bad_value;  /* 0 < tol < 1 */
        cfg.algo.max_iter = d[1];
        memcpy(&cfg.algo.tol_px, d + 2, 4);
        break;
    case 6: /* SENSOR: 10 x f32 (h rho_x rho_y psi phi n pitch d_x d_y seam_px) */
        if (n != 41) goto bad_length;
        /* h > 0, n >= 1, pitch > 0 (finite), |seam| < 1 (the sign shifted out) */
        if (CMD_U32(1) - 1u >= F32_INF - 1u || CMD_U32(21) - F32_ONE >= F32_INF - F32_ONE ||
            CMD_U32(25) - 1u >= F32_INF - 1u || CMD_U32(37) << 1 >= F32_ONE << 1)
            goto bad_value;
        memcpy(&cfg.algo.h, d + 1, 40);
        config_apply();
        break;
    case 9: /* PEAK_MODEL: 9 x f32 (e c4 c5 f k umax2 umax c1 c2, ss_peak_t): c4 > 0,
               0.5 <= umax <= 8 px; the derived k e f umax2 are the sender's (ss411_cal) */
        if (n != 1 + sizeof(ss_peak_t)) goto bad_length;
        /* c4 > 0 (finite), 0.5 <= umax <= 8 (0x3F000000 .. 0x41000000) */
        if (CMD_U32(1 + offsetof(ss_peak_t, c4)) - 1u >= F32_INF - 1u ||
            CMD_U32(1 + offsetof(ss_peak_t, umax)) - 0x3F000000ul > 0x41000000ul - 0x3F000000ul)
            goto bad_value;
        memcpy(&cfg.algo.peak, d + 1, sizeof(ss_peak_t));
        config_apply();
        break;
    case 7: /* DEFAULTS */
        if (n != 1) goto bad_length;
        config_defaults();
        config_apply();
        break;
    case 8: /* EXPOSURE_LIMITS max_us u16, target u16, min u16 */
        if (n != 7) goto bad_length;
        v = get_u16(d + 1);
        if (v < EXPOSURE_MIN_US || v > EXPOSURE_MAX_US || get_u16(d + 3) > 3600) goto bad_value;
        memcpy(&cfg.exposure_max_us, d + 1, 6);  /* exposure_max_us, target_counts, min_counts */
        break;
    case 10: /* SUN_LINE sun_q8 u16 (the stray-light rule's K, config.h): not 0 */
        if (n != 3) goto bad_length;
        v = get_u16(d + 1);
        if (v == 0) goto bad_value;
        cfg.sun_q8 = v;
        break;
    default:
        goto bad_value;
    }
    config_seal();
    ack_empty(0x08);
    return;
bad_length:
    nack(0x08, NACK_LENGTH);
    return;
bad_value:
    nack(0x08, NACK_VALUE);
}

/* PATCH: addr u16, data (1..RX_MAX-9 bytes), crc u16 of data. The data's CRC is checked
   before anything is written; a chunk that starts a page erases it first; the flash
   is read back and its CRC checked before the ACK. */
static void cmd_patch(__xdata uint8_t *d, uint8_t n)
{
    uint16_t addr, len, crc;
    if (n < 5) {
        nack(0x0B, NACK_LENGTH);
        return;
    }
    addr = get_u16(d);
    len = n - 4;
    crc = get_u16(d + 2 + len);
    if (crc16_xram(d + 2, len) != crc) {
        nack(0x0B, NACK_CRC);
        return;
    }
    if (addr < PATCH_FIRST || addr + len > PATCH_END || addr + len < addr) {
        nack(0x0B, NACK_ADDRESS);
        return;
    }
    flash_key = 0xA5;
    if ((addr & 0x1FF) == 0) flash_erase_page(addr);
    flash_write(addr, d + 2, len);
    flash_key = 0;
    if (crc16_flash(addr, len) != crc) {
        nack(0x0B, NACK_FLASH);
        return;
    }
    reply_begin(0x0B, 1);
    reply_u16(crc);
    reply_end();
}

void report_seal(void) { report_crc = crc16_xram((const __xdata uint8_t *)&report, sizeof(report)); }

/* The report goes out as it was completed, or (when its CRC does not check out) without
   a fix: never a changed vector with the valid bit. The configuration is checked (and
   reloaded when it fails) too; the report stands then, made and checked before the
   configuration changed. */
static void cmd_sun_vector(void)
{
    config_check();
    if (crc16_xram((const __xdata uint8_t *)&report, sizeof(report)) != report_crc) {
        check_errors++;
        report.x = report.y = report.z = 0.0f;
        report.m_x = report.m_y = 0.0f;
        report.status &= ~0x01;
        report.fault = FW_FAULT_CHECK;
        report_seal();
    }
    reply_begin(0x09, 1);
    reply_data((const __xdata uint8_t *)&report, sizeof(report));
    reply_end();
}

static void cmd_telemetry(void)
{
    reply_begin(0x04, 1);
    reply_u16(frame_counter);
    reply_u16(rx_frames);
    reply_u16(rx_errors);
    reply_u16(rx_bad_crc);
    reply_u16(rx_too_short);
    reply_u16(not_for_us);
    reply_u16(nacks);
    reply_u16(report.exposure_us);
    reply_u16((uint16_t)report.temperature);
    reply_end();
}

void nsp_reply_crc(uint16_t crc)
{
    uint8_t src = last_src;
    last_src = crc_src;
    reply_begin(0x06, 1);
    reply_u16(crc);
    reply_end();
    last_src = src;
}

uint8_t nsp_poll(void)
{
    uint8_t n, code, poll;
    __xdata uint8_t *d;
    if (!rx_ready) return 0;
    n = rx_len;
    /* the receiver delivers only frames of 5 bytes or more with a good CRC */
    if (rx_buf[0] != NSP_ADDR) {
        not_for_us++;
        goto done;
    }
    rx_frames++;
    last_src = rx_buf[1];
    code = rx_buf[2] & 0x1F;
    poll = rx_buf[2] & 0x80;
    d = rx_buf + 3;
    n -= 5;
    if (!poll) {
        /* no reply wanted: only SYNC acts without one */
        if (code == 0x0A && n == 0) sync_pending = 1;
        goto done;
    }
    switch (code) {
    case 0x00: /* PING */
        if (n) goto bad_length;
        reply_begin(0x00, 1);
        {
            const __code char *s = ident;
            while (*s) reply_u8((uint8_t)*s++);
        }
        reply_end();
        break;
    case 0x02: /* PEEK addr u16, length u8 (1..64): code memory */
        if (n != 3) goto bad_length;
        if (d[2] == 0 || d[2] > 64 || get_u16(d) + d[2] > 0x7E00u) {
            nack(code, NACK_VALUE);
            break;
        }
        reply_begin(0x02, 1);
        {
            static __xdata uint16_t a;
            static __xdata uint8_t k;
            a = get_u16(d);
            for (k = d[2]; k; k--) reply_u8(flash_read(a++));
        }
        reply_end();
        break;
    case 0x04:
        if (n) goto bad_length;
        cmd_telemetry();
        break;
    case 0x06: /* CRC of the application area 0x0000-0x73FF: the code scan answers it
                  (main.c, a few ms) while commands keep being served */
        if (n) goto bad_length;
        crc_src = last_src;
        crc_requests++;
        break;
    case 0x07:
        cmd_app_telemetry(d, n);
        break;
    case 0x08:
        cmd_app_command(d, n);
        break;
    case 0x09:
        if (n) goto bad_length;
        cmd_sun_vector();
        break;
    case 0x0A:
        if (n) goto bad_length;
        sync_pending = 1;
        ack_empty(0x0A);
        break;
    case 0x0B:
        cmd_patch(d, n);
        break;
    default:
        nack(code, NACK_UNKNOWN);
    }
    goto done;
bad_length:
    nack(code, NACK_LENGTH);
done:
    rx_ready = 0;
    return 1;
}
