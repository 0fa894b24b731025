/* SS-411 image processing: the algorithms of Enright and Sinclair, "Algorithm
 * Enhancements for the SS-411 Digital Sun Sensor" (docs: firmware/README.md).
 *
 *   ss_background   dark level of the image (min of 8-pixel block means)
 *   ss_segment      physical peaks: the state machine (threshold 25 %, dip 33 %)
 *   ss_assign       logical to physical peaks by the known spacings (eq. 5)
 *   ss_nlsq_*       peak position estimation: NLSQ, eqs. 6-22, rational model eq. 18
 *   ss_optics       sun vector from the pair positions (eqs. 15-16)
 *
 * Plain C99 for SDCC (mcs51, float) and for the host compiler: with SS_REAL_DOUBLE
 * defined, real_t is double (the off-line reference), else float. No hardware access,
 * no heap, no recursion; every buffer is the caller's or static.
 */
#ifndef SS411_H
#define SS411_H

#include <stdint.h>

#ifdef SS_REAL_DOUBLE
typedef double real_t;
#else
typedef float real_t;
#endif

#include "ss_mem.h"

/* Every object the algorithms get a pointer to is in XRAM (SS_XD: 2-byte pointers). */
#define SS_XD SS_XDATA

#define SS_PIXELS 256
#define SS_MAX_PEAKS 8     /* physical peaks kept by the segmentation */
#define SS_MAX_PARAMS 6    /* type 0: a1 a2 b1 b2 mx1 my1 */
#define SS_ADC_FULL 4095u

/* Why a measurement has no fix (telemetry `fault`; docs/ICD.md). */
enum ss_fault {
    SS_OK = 0,
    SS_FAULT_DARK = 1,          /* brightest pixel too far below the target at the longest exposure */
    SS_FAULT_SATURATED = 2,     /* saturated at the shortest exposure */
    SS_FAULT_FEW_PEAKS = 3,     /* fewer than three physical peaks */
    SS_FAULT_MANY_PEAKS = 4,    /* more than four physical peaks */
    SS_FAULT_SPACING = 5,       /* no assignment matches the slit spacings (eq. 5) */
    SS_FAULT_SINGULAR = 6,      /* the NLSQ normal equations are singular */
    SS_FAULT_DIVERGED = 7,      /* the fit left the array or an amplitude went negative */
    SS_FAULT_FIELD = 8,         /* the positions have no outside direction (eq. 16) */
    SS_FAULT_AMBIGUOUS = 10     /* ss_assign_stray: more than one set of peaks could be the sun's (9 is the firmware's failed check, protocol.h) */
};

/* Tests of a float in XRAM without SDCC's float compares (a call each; SDCC's floats are
 * IEEE single, little-endian): SS_NONZERO, x != 0 (from the exponent: a denormal counts
 * as 0); SS_SECTION2, x >= 127.5, the pixel position of the joint (IEEE singles order
 * as their bits read as signed integers when one of them is positive; 0x42FF0000 is
 * 127.5). */
#ifdef __SDCC
#define SS_NONZERO(x) (((const SS_XDATA uint8_t *)&(x))[3] & 0x7Fu || ((const SS_XDATA uint8_t *)&(x))[2] & 0x80u)
#define SS_SECTION2(x) (*(const SS_XDATA int32_t *)&(x) >= 0x42FF0000L)
#else
#define SS_NONZERO(x) ((x) != 0)
#define SS_SECTION2(x) ((x) >= 127.5)
#endif

/* The unit's peak model (paper eq. 18; defaults: algo/peak_model_coeffs.h; fitted per
 * unit by ss411_cal, docs/CALIBRATION.md): with v = u^2, u pixels from the line,
 *   I(u) = (c1 v^2 + c2 v + 1) / (c4 v^2 + c5 v + 1) for |u| < umax, 0 beyond
 * (C3 = C6 = 1: I(0) = 1; c4 > 0, the denominator positive, the numerator's root at umax),
 * and what ss_nlsq_iterate evaluates, derived by whoever sets the coefficients (the host:
 * ss_peak_derive, in double before the upload; the firmware only checks and stores them):
 *   I = K + (E v + F) / ((c4 v + c5) v + 1),  K = c1 / c4, E = c2 - K c5, F = 1 - K. */
typedef struct {
    /* in the order of their offsets' cost: SDCC reaches a field at offset n of a pointer
       with n INC DPTR, and these are read per pixel (e twice) */
    real_t e, c4, c5, f, k, umax2;
    real_t umax, c1, c2;
} ss_peak_t;
#ifndef __SDCC
/* k, e, f, umax2 from c1 .. umax (host only: the firmware gets them uploaded) */
void ss_peak_derive(ss_peak_t *m);
#endif

/* The configuration the algorithms read (a subset of the firmware's flash config). */
typedef struct {
    uint8_t peak_pct;      /* segmentation threshold, % of the image peak (25) */
    uint8_t dip_pct;       /* dip that separates peaks, % drop from the peak (33) */
    uint8_t max_iter;      /* NLSQ iteration cap (10) */
    uint8_t reserved;      /* host only: SS_OPT_PAPER makes ss_process use ss_assign alone */
    real_t tol_px;         /* NLSQ exit when both position updates are below this (pixels) */
    real_t spacing_tol_px; /* eq. 5: largest accepted sqrt(Phi), pixels */
    /* Sensor constants (Table 4): m, rad, m, m, -, m */
    real_t h, rho_x, rho_y, psi, phi, n_glass, pitch, d_x, d_y;
    /* The seam between the two 128-pixel segments (paper Figure 15), pixels: pixel
     * k >= 128 sees the light at k + seam_px. ss_seam_correct moves each line at or above
     * pixel 127.5 by it (half of it per line onto its pair's mean); 0 = a monolithic array. */
    real_t seam_px;
    ss_peak_t peak;
} ss_params_t;

/* Quantities derived once from ss_params_t (ss_derive). */
typedef struct {
    real_t sx_px;          /* x pair spacing 2 L_x / Delta X, pixels */
    real_t sy_px;          /* y pair spacing 2 L_y / Delta X */
    real_t kx, ky;         /* Delta X cos psi, Delta X sin psi (m per pixel) */
    real_t cphi, sphi;     /* cos phi, sin phi */
} ss_derived_t;

/* The peak model ss_nlsq_iterate evaluates: a copy of p->peak made by the last
 * ss_derive(p, ...), at a fixed XRAM address (each field one MOV DPTR,#addr away; through
 * a pointer each read cost a pointer load and INC DPTRs). */
extern SS_XD ss_peak_t ss_peak;

typedef struct {
    uint8_t count;                 /* physical peaks found (may exceed SS_MAX_PEAKS: not stored) */
    uint8_t index[SS_MAX_PEAKS];   /* pixel of each, ascending */
    uint16_t value[SS_MAX_PEAKS];  /* background-subtracted value there */
    uint16_t peak;                 /* image peak above the background */
} ss_peaks_t;

/* Logical peaks: the initial estimate for the NLSQ, and the Table 2 image type. */
typedef struct {
    uint8_t type;        /* 0..4 (Table 2) */
    uint8_t phys[4];     /* physical peak (index into ss_peaks_t) of A, B, C, D */
    real_t phi;          /* eq. 5 at the chosen case, pixels^2 */
} ss_assign_t;

/* The NLSQ state: lambda of eq. 9 with the amplitudes of Table 2's type. */
typedef struct {
    uint8_t type;
    uint8_t n_amp;                 /* 4 for type 0, 3 otherwise */
    uint8_t iterations;            /* done so far */
    uint8_t converged;
    real_t amp[4];                 /* a1 a2 b1 b2 (shared ones equal) */
    real_t mx1, my1;               /* positions of lines A and C, pixels */
    real_t rms;                    /* residual of the last iteration, ADC counts rms */
    uint16_t fit_pixels;           /* pixels inside the model's support in that iteration */
} ss_fit_t;

void ss_default_params(SS_XD ss_params_t *p);
void ss_derive(const SS_XD ss_params_t *p, SS_XD ss_derived_t *d) SS_REENT;

#ifndef __SDCC
/* Dark level: the smallest mean of 32 blocks of 8 pixels (host only: the firmware forms
 * it during the readout, hal.c det_readout). */
uint16_t ss_background(const SS_XD uint16_t *image);
#endif
/* Physical peaks of image - bg (clipped at 0); top is the image's brightest code (the
 * readout finds it: det_acquire's return value), peak_pct of top - bg the threshold. */
void ss_segment(const SS_XD uint16_t *image, uint16_t bg, uint16_t top, uint8_t peak_pct, uint8_t dip_pct,
                SS_XD ss_peaks_t *out);
#ifndef __SDCC
/* The paper's assignment, eq. 5 over the five (four peaks) or four (three peaks) cases
 * (host only: the reference's SS_OPT_PAPER). Returns SS_OK or a fault. */
uint8_t ss_assign(const SS_XD ss_peaks_t *pk, const SS_XD ss_derived_t *d, real_t spacing_tol_px, SS_XD ss_assign_t *out) SS_REENT;
#endif
/* NLSQ start from the assignment (sub-pixel peak interpolation, pair-averaged). */
void ss_nlsq_init(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_peaks_t *pk, const SS_XD ss_assign_t *as,
                  const SS_XD ss_derived_t *d, SS_XD ss_fit_t *fit) SS_REENT;
/* One iteration: S = Q^T Q and T = Q^T dbeta row by row, LU solve, update.
 * Returns SS_OK, SS_FAULT_SINGULAR or SS_FAULT_DIVERGED; sets fit->converged. */
uint8_t ss_nlsq_iterate(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_derived_t *d, real_t tol_px, SS_XD ss_fit_t *fit);
/* The seam correction (p->seam_px; nothing when it is 0) of the mean pair positions m_x,
 * m_y (m[0], m[1], pixels: mx1 + sx_px / 2, my1 + sy_px / 2 of the fit), before ss_optics. */
void ss_seam_correct(const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, const SS_XD ss_fit_t *fit, SS_XD real_t *m) SS_REENT;
/* Eqs. 15-16 from the mean pair positions (pixels). Returns SS_OK or SS_FAULT_FIELD. */
uint8_t ss_optics(const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, real_t m_x, real_t m_y, SS_XD real_t *s0) SS_REENT;
/* Solves the n x n symmetric positive definite system a x = b in place (b becomes x)
 * by elimination without pivoting; only the upper triangle of a is read, all of a
 * is overwritten; row stride SS_MAX_PARAMS. Returns 0 if singular. */
uint8_t ss_lu_solve(SS_XD real_t (*a)[SS_MAX_PARAMS], SS_XD real_t *b, uint8_t n) SS_REENT;

/* The whole chain on one image (the host reference; the firmware runs the steps with
 * its stage markers in between). */
typedef struct {
    uint8_t fault;
    uint8_t type;          /* 255 when no assignment */
    uint8_t iterations;
    uint8_t peaks;
    uint16_t bg, peak;
    real_t m_x, m_y;       /* mean pair positions, pixels, seam-corrected (adjacent: ss_seam_correct) */
    real_t rms;
    real_t s0[3];
} ss_result_t;
/* The sun's line brightness: ADC counts per us of exposure at the peak of a line at
 * normal incidence, x 256 (the flash configuration's sun_q8; docs/ICD.md). The default
 * is the board model's: 5800 V/s per unit irradiance, the 0.68 divider, 2.2 V over 4096
 * codes: 7.34 counts per us on a line centred on a pixel, 6.8 as the mean over the
 * line's position within the pixel (firmware/README.md, "Stray light"). */
#define SS_SUN_Q8_DEFAULT 5674u
/* More than four physical peaks (a glint, albedo): the set whose pair spacings match the
 * mask (eq. 5) and whose lines are as bright as the sun's at its direction (sun_q8 x
 * exposure x the fall-off), rejecting the rest (a set whose brighter pair is above
 * 1.125 of that ranks lower: ss411.c SS_STRAY_BRIGHT); SS_FAULT_AMBIGUOUS when two such sets
 * point to different directions. Up to four peaks: ss_assign. */
uint8_t ss_assign_stray(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_peaks_t *pk, const SS_XD ss_params_t *p,
                        const SS_XD ss_derived_t *d, uint16_t sun_q8, uint16_t exposure_us, SS_XD ss_assign_t *out) SS_REENT;
#ifdef __SDCC
/* XRAM the algorithms use only within a call (ss_assign_stray's search, an NLSQ
 * iteration's normal equations, ss_derive's sine in its last three floats): between
 * their calls the caller may use the first SS_SCRATCH_FREE floats (main.c: the optics'
 * results). */
#define SS_SCRATCH_FREE 30
typedef union {
    float f[SS_MAX_PARAMS * SS_MAX_PARAMS];
    float s[SS_MAX_PARAMS][SS_MAX_PARAMS];
} ss_scratch_t;
extern SS_XDATA ss_scratch_t ss_scratch;
#endif
#ifndef __SDCC
#define SS_OPT_PAPER 0x01
/* exposure_us: the image's integration time, sun_q8 as above */
void ss_process(const SS_XD uint16_t *image, const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, uint16_t sun_q8,
                uint16_t exposure_us, SS_XD ss_result_t *r);
#endif

#endif
