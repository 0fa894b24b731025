/* SS-411 digital sun sensor firmware for the C8051F411 (SDCC, large model).
 *
 * Each measurement: acquisition with auto-exposure, segmentation, assignment (eq. 5),
 * NLSQ peak position estimation (eqs. 6-22), optics (eqs. 15-16); the result waits for
 * the host's SUN_VECTOR request. Every step is delimited by a stage marker
 * (docs/STAGES.md).
 *
 * Fault tolerance (docs/RELIABILITY.md, "The firmware's defences"): the main loop runs
 * the measurement one step per pass (an exposure, a readout, segmentation with the
 * assignment, one NLSQ iteration, a verifying iteration with the optics and the checks)
 * and on every pass kicks the watchdog, writes the configuration registers again, checks
 * one slice of the code's CRC and serves a command. A result is marked valid only when
 * the verifying iteration stays put and the fit's residual, a second optics computation,
 * the configuration's CRC, the image's CRC from its readout and the complements of the
 * dark level and the peak all check out; the report then carries its own CRC until it
 * is sent. */
#include <C8051F410.h>

#include <string.h>

#include "config.h"
#include "hal.h"
#include "protocol.h"
#include "ss411.h"

__xdata uint16_t ss_image[SS_PIXELS];   /* 512 B: the frame */
/* The integration time of the image read last (the report and the simulator's image dump
   take it from here), and the one the next exposure gets (auto-exposure sets it). */
__xdata uint16_t ss_exposure_us = 300;
static __xdata uint16_t exposure_set = 300;
static __xdata uint16_t top, top_inv;   /* the frame's brightest code, and its complement */
static __pdata uint16_t bg;             /* the dark level */
static __xdata uint16_t bg_inv, image_crc;

static __xdata ss_peaks_t peaks;
static __xdata ss_assign_t assign;
static __xdata ss_fit_t fit;

/* The measurement's step, with its complement. */
#define ST_IDLE 0
#define ST_EXPOSE 1
#define ST_SEGMENT 2
#define ST_NLSQ 3
#define ST_VERIFY 4
static __xdata uint8_t state, state_inv;
static __xdata uint8_t attempt, m_status;
static __xdata uint8_t stale;           /* 1: the last measurement failed a check and was not reported */
static __xdata int16_t temperature;

/* The code's CRC: the reference (with its complement) from the first complete scan after
   reset, and the slice scan that checks it again. */
#define CODE_END PATCH_FIRST
#define SLICE 256u
#define SLICE_FAST 2048u
static __xdata uint16_t code_ref, code_ref_inv, scan_addr, scan_crc;

#define STATUS_VALID 0x01
#define STATUS_SATURATED 0x02
#define STATUS_DARK 0x04
#define STATUS_EXPOSURE_LIMIT 0x08

/* The fit's rms residual of a clean image stays below a few tens of counts
   (docs/RELIABILITY.md); stray lines within the fit's reach of a sun line add to it: up
   to 400 counts the fits of the glint sets were within 0.7 deg, above it some were off
   by more than 1 deg (firmware/README.md, "Stray light") */
#define RMS_MAX 400.0f

/* Saturation shows as codes near the divider's ceiling (docs/BOARD.md: 3798). */
#define SATURATION_CODE 3700

static uint8_t inputs_ok(void);
static uint8_t step_expose(void);
static void finish(uint8_t fault);

/* What a step returns when the measurement goes on (or was dropped); else its fault, and
   the main loop finishes the measurement with it (finish() called from the main loop
   itself keeps the stack within its budget). */
#define GOING_ON 0xFF

static void set_state(uint8_t s)
{
    state = s;
    state_inv = ~s;
}

/* Auto-exposure: up to four readouts, each scaling the integration time so that the
   brightest pixel lands near cfg.target_counts above the dark level. After each readout:
   AGAIN to expose again (at exposure_set), or the image's fault. */
#define AGAIN 0xFF
static uint8_t exposure_next(void)
{
    static __xdata uint32_t next;
    uint16_t signal = top > bg ? top - bg : 0;
    if (cfg.exposure_us) {
        if (top >= SATURATION_CODE) m_status |= STATUS_SATURATED;
        return SS_OK;
    }
    if (top >= SATURATION_CODE) {
        if (exposure_set <= EXPOSURE_MIN_US) {
            m_status |= STATUS_SATURATED | STATUS_EXPOSURE_LIMIT;
            return SS_FAULT_SATURATED;
        }
        exposure_set = exposure_set / 4 > EXPOSURE_MIN_US ? exposure_set / 4 : EXPOSURE_MIN_US;
        goto again;
    }
    next = signal ? (uint32_t)exposure_set * cfg.target_counts / signal : (uint32_t)cfg.exposure_max_us;
    if (next > cfg.exposure_max_us) next = cfg.exposure_max_us;
    if (next < EXPOSURE_MIN_US) next = EXPOSURE_MIN_US;
    /* within -50 % / +40 % of the target: use this image, aim the next one */
    if (signal >= cfg.target_counts / 2 && signal <= cfg.target_counts + cfg.target_counts / 2 * 4 / 5) {
        exposure_set = (uint16_t)next;
        return SS_OK;
    }
    if (signal < cfg.target_counts / 2 && exposure_set >= cfg.exposure_max_us) {
        m_status |= STATUS_EXPOSURE_LIMIT;
        if (signal < cfg.min_counts) {
            m_status |= STATUS_DARK;
            return SS_FAULT_DARK;
        }
        return SS_OK;
    }
    exposure_set = (uint16_t)next;
again:
    if (++attempt < 4) return AGAIN;
    /* the last image stands unless it is unusable */
    if (top >= SATURATION_CODE) {
        m_status |= STATUS_SATURATED;
        return SS_FAULT_SATURATED;
    }
    if (signal < cfg.min_counts) {
        m_status |= STATUS_DARK;
        return SS_FAULT_DARK;
    }
    return SS_OK;
}

/* The result of the measurement (a fault, or the fit's positions through the optics). */
/* s0: x, y, z, m_x, m_y; s1: x, y, z again. In the algorithms' scratch XRAM (ss411.h),
   free between their calls. */
#define s0 ss_scratch.f
#define s1 (ss_scratch.f + 5)
static void finish(uint8_t fault)
{
    static __xdata uint8_t k, diff;
    memset(s0, 0, 5 * sizeof(float));
    if (fault == SS_OK) {
        stage_begin(STAGE_OPTICS);
        s0[3] = fit.mx1 + 0.5f * derived.sx_px;
        s0[4] = fit.my1 + 0.5f * derived.sy_px;
        if (SS_NONZERO(cfg.algo.seam_px)) ss_seam_correct(&cfg.algo, &derived, &fit, s0 + 3);
        fault = ss_optics(&cfg.algo, &derived, s0[3], s0[4], s0);
        stage_end(STAGE_OPTICS);
    }
    if (fault == SS_OK) {
        /* the checks before the valid bit: the optics once more (s0 is a unit vector by
           construction: the same bits twice are one), the fit's residual, the
           configuration's CRC, the image's CRC, the complements */
        ss_optics(&cfg.algo, &derived, s0[3], s0[4], s1);
        diff = 0;
        for (k = 0; k < 3 * sizeof(float); k++) diff |= ((__xdata uint8_t *)s0)[k] ^ ((__xdata uint8_t *)s1)[k];
        if (diff || !(fit.rms < RMS_MAX) || !inputs_ok()) fault = FW_FAULT_CHECK;
        if (fault != SS_OK) memset(s0, 0, 5 * sizeof(float));
    }
    if (fault == FW_FAULT_CHECK) {
        /* A failed check: the measurement is made again at once and the last report
           stands meanwhile, once; a second failure in a row is reported. */
        check_errors++;
        if (!stale) {
            stale = 1;
            sync_pending = 1;
            set_state(ST_IDLE);
            stage_end(STAGE_MEASUREMENT);
            return;
        }
    }
    stale = 0;
    memcpy(&report.x, s0, 12);
    memcpy(&report.m_x, s0 + 3, 8);
    report.status = (m_status & (uint8_t)~STATUS_VALID) | (fault == SS_OK ? STATUS_VALID : 0);
    report.fault = fault;
    report.image_type = assign.type;
    report.iterations = fit.iterations;
    report.residual = fit.rms;
    report.exposure_us = ss_exposure_us;
    report.temperature = temperature;
    report.frame = frame_counter;
    report_seal();
    set_state(ST_IDLE);
    stage_end(STAGE_MEASUREMENT);
}

/* The measurement's steps, one per main-loop pass. */
static uint8_t measure_start(void)
{
    config_check();
    stage_begin(STAGE_MEASUREMENT);
    stage_begin(STAGE_ACQUISITION);
    attempt = 0;
    m_status = 0;
    if (cfg.exposure_us) exposure_set = cfg.exposure_us;
    set_state(ST_EXPOSE);
    det_start(exposure_set);
    return det_left() ? GOING_ON : step_expose();
}

/* The readout (waiting for the rest of the exposure), then the next exposure at once
   while it is shorter than 0.25 ms; a longer one ends in a later pass. The main loop comes
   here within 1 ms of an exposure's end, skipping the rest of its pass, so an exposure
   lasts what it should. The longest such pass: a 1 ms wait, then four readouts (1.4 ms
   each) and three exposures of at most 0.25 ms, about 7.4 ms. */
static uint8_t step_expose(void)
{
    uint8_t fault;
    for (;;) {
        top = det_readout(ss_image, &bg);
        ss_exposure_us = exposure_set;
        fault = exposure_next();
        if (fault != AGAIN) break;
        det_start(exposure_set);
        if (det_left()) return GOING_ON;
    }
    image_crc = det_crc;
    top_inv = ~top;
    bg_inv = ~bg;
    temperature = hal_temperature();
    frame_counter++;
    stage_end(STAGE_ACQUISITION);
    fit.iterations = 0;
    fit.rms = 0.0f;
    assign.type = 255;
    if (fault != SS_OK) return fault;
    set_state(ST_SEGMENT);
    return GOING_ON;
}

/* The inputs of the steps: the image as read (its CRC), the dark level and the peak (their
   complements), the configuration (its CRC; a bad one is reloaded). */
static uint8_t inputs_ok(void)
{
    return det_image_crc(ss_image) == image_crc && top == (uint16_t)~top_inv && bg == (uint16_t)~bg_inv &&
           config_check();
}

/* Before each step after the acquisition: a SYNC in continuous mode drops the measurement
   in progress; an input that no longer checks out (an upset since the readout) is a
   failed check (finish: the measurement is made again at once). SS_OK: go on; else what
   the step returns. */
static uint8_t dropped(void)
{
    if (!inputs_ok()) return FW_FAULT_CHECK;
    if (!(sync_pending && cfg.mode == MODE_CONTINUOUS)) return SS_OK;
    set_state(ST_IDLE);
    stage_end(STAGE_MEASUREMENT);
    return GOING_ON;
}

static uint8_t step_segment(void)
{
    uint8_t fault = dropped();
    if (fault != SS_OK) return fault;
    stage_begin(STAGE_SEGMENTATION);
    ss_segment(ss_image, bg, top, cfg.algo.peak_pct, cfg.algo.dip_pct, &peaks);
    stage_end(STAGE_SEGMENTATION);
    stage_begin(STAGE_ASSIGNMENT);
    fault = ss_assign_stray(ss_image, bg, &peaks, &cfg.algo, &derived, cfg.sun_q8, ss_exposure_us, &assign);
    if (fault == SS_OK) ss_nlsq_init(ss_image, bg, &peaks, &assign, &derived, &fit);
    stage_end(STAGE_ASSIGNMENT);
    if (fault != SS_OK) {
        assign.type = 255;
        return fault;
    }
    set_state(ST_NLSQ);
    return GOING_ON;
}

static uint8_t step_nlsq(void)
{
    uint8_t fault = dropped();
    if (fault != SS_OK) return fault;
    stage_begin(STAGE_NLSQ);
    fault = ss_nlsq_iterate(ss_image, bg, &derived, cfg.algo.tol_px, &fit);
    stage_end(STAGE_NLSQ);
    if (fault != SS_OK) return fault;
    if (fit.converged || fit.iterations >= cfg.algo.max_iter) set_state(ST_VERIFY);
    return GOING_ON;
}

/* One more iteration from the result: a fit that an upset pushed somewhere else (a
   counter, a matrix, a position hit during the iterations) moves; a good one stays within
   VERIFY_PX. The result stays the one the iterations gave. */
#define VERIFY_PX 0.02f

static uint8_t moved(float a, float b)
{
    a -= b;
    return !(a < VERIFY_PX && a > -VERIFY_PX);
}

static uint8_t step_verify(void)
{
    static __xdata float kept[3];  /* mx1, my1, rms */
    static __xdata uint8_t it;
    uint8_t fault = dropped();
    if (fault != SS_OK) return fault;
    memcpy(kept, &fit.mx1, sizeof(kept));
    it = fit.iterations;
    stage_begin(STAGE_NLSQ);
    fault = ss_nlsq_iterate(ss_image, bg, &derived, cfg.algo.tol_px, &fit);
    stage_end(STAGE_NLSQ);
    if (fault == SS_OK && (moved(fit.mx1, kept[0]) || moved(fit.my1, kept[1]))) fault = FW_FAULT_CHECK;
    memcpy(&fit.mx1, kept, sizeof(kept));
    fit.iterations = it;
    return fault;
}

/* One slice of the code's CRC (a bigger one while a CRC command waits): at the end of
   the area the CRC command's reply, and a reset if the code differs from start-up. */
static void code_check_step(void)
{
    static __xdata uint16_t n;
    n = crc_requests ? SLICE_FAST : SLICE;
    if (scan_addr >= CODE_END) scan_addr = 0;   /* an upset of the scan itself */
    if (n > CODE_END - scan_addr) n = CODE_END - scan_addr;
    scan_crc = crc0_flash_run(scan_addr ? scan_crc : 0xFFFF, scan_addr, n);
    scan_addr += n;
    if (scan_addr < CODE_END) return;
    scan_addr = 0;
    n = crc0_reflect(scan_crc);
    while (crc_requests) {
        crc_requests--;
        nsp_reply_crc(n);
    }
    if (code_ref != (uint16_t)~code_ref_inv) {
        /* no reference yet (the first scan after reset: both 0), or an upset of it */
        if (code_ref_inv) check_errors++;
        code_ref = n;
        code_ref_inv = ~n;
    } else if (n != code_ref) {
        sw_reset();
    }
}

void main(void)
{
    uint8_t r;
    hal_init();
    config_load();
    report.fault = SS_FAULT_DARK;
    report.image_type = 255;
    report_seal();
    set_state(ST_IDLE);
    /* the first readout after power-up has integrated since power-up: discard it */
    det_flush();
    for (;;) {
        /* The only place the watchdog is kicked. A pass serves a command or does a step
           of the measurement, not both: the longest pass is the verifying NLSQ iteration
           with the optics and the checks (8.3 ms with the asm multiply, 10.5-11.0 ms with the
           C one), or a PATCH (7 ms); hal.h, WDT_CPL5. */
        wdt_kick();
        hal_refresh();
        if (state != (uint8_t)~state_inv) sw_reset();
        if (state == ST_EXPOSE && det_left() < 4) {
            r = step_expose();
        } else {
            /* the code scan runs while measuring (in MODE 0 the CPU idles otherwise) */
            if (state | crc_requests | cfg.mode) code_check_step();   /* ST_IDLE 0, MODE_CONTINUOUS 1 */
            if (nsp_poll() || state == ST_EXPOSE) continue;
            if (crc_requests) continue;  /* the CRC reply first: a few ms */
            if (state == ST_SEGMENT)
                r = step_segment();
            else if (state == ST_NLSQ)
                r = step_nlsq();
            else if (state == ST_VERIFY)
                r = step_verify();
            else if (cfg.mode == MODE_CONTINUOUS || sync_pending) {
                sync_pending = 0;
                r = measure_start();
            } else
                goto idle;
        }
        if (r != GOING_ON) finish(r);
        continue;
    idle:;
        /* Nothing to do until a byte arrives: PCON idle stops the CPU clock (the
           peripherals run) until an interrupt; the watchdog is off meanwhile (the next
           pass restarts it). With interrupts off, nothing can slip in between the test
           and the sleep; a UART interrupt that arrives meanwhile stays pending, and SETB
           EA followed by ORL PCON goes idle only for it to end the idle at once (the
           instruction after a write to IE always executes before an interrupt is taken). */
#ifndef SS411_NO_IDLE
        EA = 0;
        if (!rx_ready && !sync_pending && cfg.mode != MODE_CONTINUOUS) {
            wdt_off();
            EA = 1;
            PCON |= 0x01;   /* IDLE */
        }
        EA = 1;
#endif
    }
}
