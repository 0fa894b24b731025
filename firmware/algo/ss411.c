/* SS-411 image processing (see ss411.h). One file so that SDCC's large model keeps
 * the hot loops' statics together; each step is its own function and stage. */
#include "ss411.h"

#include <math.h>
#include <string.h>

#include "peak_model_coeffs.h"

#ifdef __SDCC
/* Loop induction variables only in ss_nlsq_iterate and ss_lu_solve (the file is built
   with them: 370 B less flash there, no more clocks); elsewhere as before: sdcdb 4.2
   mis-steps the firmware when all of the file has them (tests/app/sdcdb_firmware_test.py). */
#pragma save
#pragma noinduction
#endif

#ifdef SS_REAL_DOUBLE
#define SS_SQRT(x) sqrt(x)
#define SS_COS(x) cos(x)
#define SS_SIN(x) sin(x)
#define R(x) (x)
#else
#ifdef __SDCC
#define SS_SQRT(x) ss_sqrt(x)
static float ss_sqrt(float x) SS_REENT;
#define SS_COS(x) ss_cos(x)
#define SS_SIN(x) ss_sin(x)
static float ss_sin(float x);
static float ss_cos(float x);
#else
#define SS_SQRT(x) sqrtf(x)
#define SS_COS(x) cosf(x)
#define SS_SIN(x) sinf(x)
#endif
#define R(x) ((float)(x))
#endif

static real_t ss_abs(real_t x) { return x < 0 ? -x : x; }

SS_XD ss_peak_t ss_peak;

/* ss_derive's last step, in a function of its own: when the reentrant ss_derive set
   ss_peak itself (then a pointer), sdcdb lost its call stack during start-up (it reported main's exit:
   ctest sdcdb_firmware); why is not understood */
static void ss_use_peak(const SS_XD ss_peak_t *m) { ss_peak = *m; }

#ifndef __SDCC
void ss_peak_derive(ss_peak_t *m)
{
    m->k = m->c1 / m->c4;
    m->e = m->c2 - m->k * m->c5;
    m->f = R(1) - m->k;
    m->umax2 = m->umax * m->umax;
}
#endif

/* The peak model of the nominal unit (peak_model_coeffs.h), with its derived values */
#define PEAK_K (PEAK_C1 / PEAK_C4)
#define PEAK_DEFAULT                                                                   \
    {R(PEAK_C2 - PEAK_K * PEAK_C5), R(PEAK_C4), R(PEAK_C5), R(PEAK_C3 - PEAK_K * PEAK_C6), \
     R(PEAK_K), R(PEAK_UMAX2), R(PEAK_UMAX), R(PEAK_C1), R(PEAK_C2)}

/* The defaults, copied (a table and a copy: 230 B less flash than the stores) */
static const SS_CODE ss_params_t kDefaultParams = {
    .peak_pct = 25,
    .dip_pct = 33,
    .max_iter = 10,
    .reserved = 0,
    .tol_px = R(1e-4),
    .spacing_tol_px = R(5.0),
    .h = R(4.0e-3),
    .rho_x = R(-5.7e-3),
    .rho_y = R(-5.7e-3),
    .psi = R(0.785398163397448),
    .phi = R(0.0),
    .n_glass = R(1.51),
    .pitch = R(63.5e-6),
    .d_x = R(7.5e-4),
    .d_y = R(2.5e-4),
    .seam_px = R(0.0),
    .peak = PEAK_DEFAULT,
};

void ss_default_params(SS_XD ss_params_t *p)
{
    *p = kDefaultParams;
}

void ss_derive(const SS_XD ss_params_t *p, SS_XD ss_derived_t *d) SS_REENT
{
    real_t c = SS_COS(p->psi), s = SS_SIN(p->psi);
    d->kx = p->pitch * c;
    d->ky = p->pitch * s;
    d->sx_px = R(2) * p->d_x / d->kx;
    d->sy_px = R(2) * p->d_y / d->ky;
    d->cphi = SS_COS(p->phi);
    d->sphi = SS_SIN(p->phi);
    ss_use_peak(&p->peak);
}

#ifndef __SDCC
/* (host only: the firmware sums the blocks during the readout, hal.c det_readout) */
uint16_t ss_background(const SS_XD uint16_t *image)
{
    /* hot locals in direct RAM (the medium model's default is the XRAM page) */
    SS_DATA uint16_t best, sum;
    SS_DATA uint8_t b, k;
    const SS_XD uint16_t *SS_DATA px = image;
    best = 0xFFFF;
    b = SS_PIXELS / 8;
    do {
        sum = 0;  /* 8 x 4095 fits */
        k = 8;
        do {
            sum += *px++;
        } while (--k);
        sum = (sum + 4) >> 3;
        if (sum < best) best = sum;
    } while (--b);
    return best;
}
#endif

/* (x * y) >> 8 and x * y for 16 x 8 bits, from two 8 x 8 products: SDCC compiles the
 * product of two unsigned chars to one MUL AB, where a 16- or 32-bit product would call
 * __mulint/_mullong (and a function that calls nothing has its locals overlaid). */
#define MUL8(x, y) ((uint16_t)((uint8_t)(x) * (uint8_t)(y)))
#define MUL16X8_SHR8(x, y) ((uint16_t)(MUL8((x) >> 8, (y)) + (MUL8((x), (y)) >> 8)))
#define MUL16X8(x, y) (((uint32_t)MUL8((x) >> 8, (y)) << 8) + MUL8((x), (y)))

/* 8.8 fixed-point fraction ((100 - dip_pct) * 256 + 50) / 100 by restoring division
 * (no library call): the quotient is below 256 for dip_pct in 1..99. */
static const SS_CODE uint16_t kHundredShl[8] = {12800, 6400, 3200, 1600, 800, 400, 200, 100};

/* The paper's state machine: pixel k is a physical peak when image[k] is above the
 * threshold and is the greatest value since the start of the image or the last dip,
 * a dip being a drop of at least dip_pct % below that greatest value. A peak needs a
 * dip on both sides (the image's ends count as dips): the lowest value between the
 * previous dip and the maximum must be below the dip level too, so that the falling
 * flank of one peak never yields another. A peak is recorded at the dip that ends it
 * (or at the end of the image).
 *
 * The threshold max(1, ceil(peak x peak_pct / 100)) and keep_q8 are quotients by
 * 100, formed by restoring division; the dip level is vmax x keep_q8 >> 8
 * (keep_q8 < 256). No multiplication or division calls: the function is a leaf and
 * SDCC overlays its locals. */
void ss_segment(const SS_XD uint16_t *image, uint16_t bg, uint16_t top, uint8_t peak_pct, uint8_t dip_pct,
                SS_XD ss_peaks_t *out)
{
    /* hot locals in direct RAM (the medium model's default is the XRAM page) */
    SS_DATA uint16_t vmax, dip_level, run_min, v, bgd;
    SS_DATA uint8_t k;
    const SS_XD uint16_t *SS_DATA px = image;
    uint16_t peak, before, rem, thr;
    uint32_t p100, d100;
    uint8_t imax, stale, keep_q8, n;

    bgd = bg;
    imax = 0;
    n = 0;

    peak = top > bgd ? top - bgd : 0;
    out->peak = peak;
    /* thr = ceil(peak x peak_pct / 100), at least 1 */
    p100 = MUL16X8(peak, peak_pct);
    d100 = 100ul << 15;
    thr = 0;
    for (k = 0; k < 16; k++) {
        thr <<= 1;
        if (p100 >= d100) {
            p100 -= d100;
            thr |= 1;
        }
        d100 >>= 1;
    }
    if (p100 || !thr) thr++;

    rem = (uint16_t)((uint8_t)(100u - dip_pct)) * 256u + 50u;
    keep_q8 = 0;
    for (k = 0; k < 8; k++) {
        keep_q8 <<= 1;
        if (rem >= kHundredShl[k]) {
            rem -= kHundredShl[k];
            keep_q8 |= 1;
        }
    }

    vmax = 0;
    dip_level = 0;
    stale = 0;
    run_min = 0;   /* the start of the image is a dip */
    before = 0;    /* lowest value before the current maximum */
    /* k counts the 256 pixels in 8 bits: do { } while (++k) */
    k = 0;
    do {
        v = *px++;
        v = v > bgd ? v - bgd : 0;
        if (v < run_min) run_min = v;
        if (v > vmax) {
            vmax = v;
            imax = k;
            before = run_min;
            stale = 1;
            continue;
        }
        if (v == vmax) continue;
        if (stale) {
            dip_level = MUL16X8_SHR8(vmax, keep_q8);
            stale = 0;
        }
        if (v <= dip_level) {
            if (vmax >= thr && before <= dip_level) {
                if (n < SS_MAX_PEAKS) {
                    out->index[n] = imax;
                    out->value[n] = vmax;
                }
                n++;
            }
            /* a new search starts at the dip */
            vmax = v;
            imax = k;
            run_min = v;
            before = v;
            stale = 1;
        }
    } while (++k);
    if (stale) dip_level = MUL16X8_SHR8(vmax, keep_q8);
    if (vmax >= thr && before <= dip_level) {
        if (n < SS_MAX_PEAKS) {
            out->index[n] = imax;
            out->value[n] = vmax;
        }
        n++;
    }
    out->count = n;
}

#ifndef __SDCC
/* The paper's assignment (host only: the firmware runs ss_assign_stray, which gives the
 * same choice on clean images; ss_process with SS_OPT_PAPER, the tests). */
/* Eq. 5 cases. Four peaks p0 < p1 < p2 < p3: the x pair (A, B) is one of five pairs,
 * the y pair (C, D) the other two (x = {p1, p2} would put the y pair, 11 px apart,
 * around the x pair, 33 px apart: impossible). Three peaks q0 < q1 < q2: one
 * physical peak carries an x and a y line; the four possible cases give the
 * Table 2 types. Entries: A, B, C, D as physical indices, then the type. */
static const SS_CODE uint8_t kCases4[5][5] = {
    {0, 1, 2, 3, 0}, {0, 2, 1, 3, 0}, {0, 3, 1, 2, 0}, {1, 3, 0, 2, 0}, {2, 3, 0, 1, 0},
};
static const SS_CODE uint8_t kCases3[4][5] = {
    {0, 2, 0, 1, 1},  /* A and C share q0 */
    {0, 1, 1, 2, 2},  /* B and C share q1 */
    {1, 2, 0, 1, 3},  /* A and D share q1 */
    {0, 2, 1, 2, 4},  /* B and D share q2 */
};

uint8_t ss_assign(const SS_XD ss_peaks_t *pk, const SS_XD ss_derived_t *d, real_t spacing_tol_px, SS_XD ss_assign_t *out) SS_REENT
{
    const SS_CODE uint8_t (*cases)[5];
    uint8_t ncases, c, best = 0;
    real_t best_phi = R(1e30);

    if (pk->count < 3) return SS_FAULT_FEW_PEAKS;
    if (pk->count > 4) return SS_FAULT_MANY_PEAKS;
    if (pk->count == 4) {
        cases = kCases4;
        ncases = 5;
    } else {
        cases = kCases3;
        ncases = 4;
    }
    for (c = 0; c < ncases; c++) {
        real_t ex = d->sx_px - (real_t)((int16_t)pk->index[cases[c][1]] - (int16_t)pk->index[cases[c][0]]);
        real_t ey = d->sy_px - (real_t)((int16_t)pk->index[cases[c][3]] - (int16_t)pk->index[cases[c][2]]);
        real_t phi = ex * ex + ey * ey;
        if (phi < best_phi) {
            best_phi = phi;
            best = c;
        }
    }
    out->phi = best_phi;
    for (c = 0; c < 4; c++) out->phys[c] = cases[best][c];
    out->type = cases[best][4];
    if (best_phi > spacing_tol_px * spacing_tol_px) return SS_FAULT_SPACING;
    return SS_OK;
}
#endif

/* Stray light (firmware/README.md, "Stray light"). A glint is a dimmer sun-like source:
 * its own four lines match the mask as well as the sun's, and so do sets mixing a pair
 * of each. What tells the sun's set apart is the absolute brightness of its lines: the
 * firmware knows the exposure, so a sun line at direction s carries
 *   E(s) = K x exposure x fall_off(s),  fall_off = cos(s) x Fresnel transmission
 * (counts in the 5 pixels around its peak, less the dark level), K (sun_q8: x 256) a
 * per-unit constant of the flash configuration. A glint's set comes out at its
 * irradiance fraction of that; a set mixing a sun pair with a glint pair points to a
 * third direction whose E matches only by coincidence.
 *
 * Every x pair and y pair of stored peaks within the spacing tolerance (eq. 5) makes a
 * candidate set, of Table 2 type 0 or, when the pairs share a peak, 1-4 (with three
 * peaks these are the paper's four cases, with four its five). A set is kept when it
 * points inside the field (75 deg) and the dimmer of its pairs' lines (each pair's
 * dimmer line, a shared peak left out: a stray line on top brightens a line, never
 * dims it) is within SS_STRAY_LO..SS_STRAY_HI of E at the set's direction; beyond four
 * peaks a shared peak must also carry two lines (1.25 E). Its score is that line's
 * misfit |l - E| / E plus Phi / 16 (1 px^2 of eq. 5 counts as 6 % of E), plus
 * SS_STRAY_BRIGHT when the brighter pair's dimmer line is above 1.125 E (no rejection:
 * a stray pair on top of one of the sun's pairs brightens it as much; but a set mixing
 * the pairs of two sources is judged at a third direction, where the pair that is not
 * the dimmer one rarely fits as well: firmware/README.md, "Stray light"); with four
 * peaks only sets of four distinct ones are candidates (the paper's five cases: a type
 * 1-4 reading of three of them is no fallback). The best score is chosen;
 * no fix (SS_FAULT_AMBIGUOUS) when another kept set on a peak the chosen one leaves out
 * scores within SS_STRAY_MARGIN of it. Integers throughout (positions in 1/16 px, X / h
 * in Q8, the fall-off from a table, brightness in counts): the target and the host make
 * the same choice. */
#define SS_STRAY_LO 18u       /* the line at least E - 18/256 E (0.93 E) */
#define SS_STRAY_HI 38u       /* ... at most E + 38/256 E (1.15 E: albedo adds to the lines) */
#define SS_STRAY_MARGIN 20u   /* score units: 1/256 of E */
#define SS_STRAY_BRIGHT 40u   /* added to the score of a set whose brighter pair's dimmer line is above 1.125 E */
#define SS_STRAY_QMAX 45397u  /* q = (X^2 + Y^2) / h^2 at 75 deg off axis (n = 1.51), Q16 */

/* fall_off x 255 at q = i / 64 (Q16: i << 10), n = 1.51 (Table 4): cos^2 = (1 - (n^2 -
 * 1) q) / (1 + q) outside (eqs. 15-16), times the Fresnel transmission relative to normal
 * incidence (the board model's; docs/BOARD.md). Another n moves E by a few % near the
 * field's edge. */
static const SS_CODE uint8_t kFallOff[46] = {
    255, 250, 246, 242, 237, 233, 229, 224, 220, 216, 212, 207, 203, 199, 195, 191,
    187, 182, 178, 174, 170, 166, 162, 157, 153, 149, 145, 140, 136, 132, 127, 123,
    118, 113, 109, 104, 99, 94, 89, 83, 78, 72, 66, 60, 53, 47,
};
/* the peaks of A, B, C, D (bits 0-3) a Table 2 type shares */
static const SS_CODE uint8_t kShared[5] = {0x00, 0x05, 0x06, 0x09, 0x0A};
/* 1 << k */
static const SS_CODE uint8_t kPeakBit[8] = {0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80};

/* The search's state. On the target it shares XRAM (ss_scratch) with the NLSQ's normal
 * equations, which are not in use while the assignment runs. Index 0 is the x
 * axis (pair A, B), 1 the y axis (pair C, D). */
typedef struct {
    const SS_XD uint16_t *image;
    const SS_XD ss_peaks_t *pk;
    uint16_t bg;
    uint32_t e0;                        /* K x exposure: E at normal incidence */
    int16_t s_q4[2];                    /* the spacings, 1/16 px */
    uint8_t tol;                        /* the tolerance, 1/16 px */
    uint16_t k[2];                      /* X / (2 h) per pixel, Q16 */
    int16_t r[2];                       /* ... at pixel 0, Q8 */
    uint8_t n;
    uint8_t idx[SS_MAX_PEAKS];          /* the peaks' pixels */
    int16_t u[2][SS_MAX_PEAKS];         /* per peak: X / (2 h), Y / (2 h) of a pair through it, Q8 */
    uint16_t sum[SS_MAX_PEAKS];         /* per peak: its 5 pixels less the dark level, >> shift */
    uint8_t p[4], t;                    /* the set: A, B (x pair), C, D (y pair); its type */
    uint16_t score;                     /* its score (0xFFFF: not kept) */
    uint8_t bits;                       /* its peaks (bit i: peak i) */
    uint8_t pass, set;
    uint16_t best;                      /* the chosen set's */
    uint8_t phys[4], type;
} ss_stray_t;

#ifdef __SDCC
SS_XDATA ss_scratch_t ss_scratch;
#define ss_S ss_scratch.s
#define st (*(SS_XDATA ss_stray_t *)&ss_scratch)
typedef char ss_stray_fits[sizeof(ss_stray_t) <= sizeof(ss_scratch) ? 1 : -1];
#else
static union {
    real_t s[SS_MAX_PARAMS][SS_MAX_PARAMS];
    ss_stray_t stray;
} ss_work;
#define ss_S ss_work.s
#define st ss_work.stray
#endif

#ifdef __SDCC
/* sin x: x reduced by the nearest multiple k pi to [-pi/2, pi/2], then its Taylor series
 * to x^13 by Horner (below 1e-9 there; float rounding dominates). ss_derive's only use,
 * once per configuration: SDCC's sinf/cosf took 1.3 KB of flash. Its temporaries are
 * the last three floats of ss_work (ss_derive never runs inside the assignment or an
 * NLSQ iteration). */
static const SS_CODE float kSinTaylor[7] = {
    1.0f, -1.6666667e-1f, 8.3333333e-3f, -1.9841270e-4f, 2.7557319e-6f, -2.5052108e-8f, 1.6059044e-10f,
};
static float ss_sin(float x)
{
    SS_XDATA float *w = &ss_S[5][3];  /* w[0] = x reduced, w[1] = x^2, w[2] = the sum */
    int16_t k;
    uint8_t i;
    k = (int16_t)(x * R(0.3183098861837907) + R(16384.5)) - 16384;
    w[0] = x - (float)k * R(3.14159265358979);
    w[1] = w[0] * w[0];
    w[2] = kSinTaylor[6];
    for (i = 6; i--;) w[2] = w[2] * w[1] + kSinTaylor[i];
    w[2] *= w[0];
    return k & 1 ? -w[2] : w[2];
}
static float ss_cos(float x) { return ss_sin(x + R(1.5707963267948966)); }

/* sqrt(x) for the NLSQ's rms and the optics (SDCC only; the host keeps sqrtf): three
 * Newton steps y <- y (3/2 - x/2 y^2) towards 1/sqrt(x) from the exponent-halving guess
 * 0x5F3759DF - (bits >> 1) (relative error below 3.5 %, then 1.8e-3, 4.7e-6, 3e-11:
 * float rounding dominates, a few ulps), then x y. SDCC's sqrtf with its frexpf and
 * ldexpf took 1.1 KB of flash. Reentrant: its 8 bytes live on the stack for the call. */
static float ss_sqrt(float x) SS_REENT
{
    union {
        float f;
        uint32_t u;
    } y;
    uint8_t i;
    if (!(x > 0)) return 0;
    y.f = x;
    y.u = 0x5F3759DFul - (y.u >> 1);
    for (i = 3; i--;) y.f = y.f * (R(1.5) - R(0.5) * x * y.f * y.f);
    return x * y.f;
}
#endif

/* The peaks' line sums and directions. A leaf (no calls, not even the compiler's
 * helpers): SDCC overlays its locals with the segmentation's. */
static void ss_stray_peaks(void)
{
    SS_DATA uint32_t e;
    SS_DATA uint16_t l, v;
    SS_DATA uint8_t a, b, c, k, t;
    const SS_XD uint16_t *SS_DATA px;
    /* E below 2^15, the line sums scaled alike (t: the shift) */
    e = st.e0;
    for (t = 0; e > 0x7FFFu; t++) e >>= 1;
    st.e0 = e;
    for (a = 0; a < st.n; a++) {
        k = st.idx[a] = st.pk->index[a];
        /* each line's flux: the 5 pixels around its peak (less sensitive than the peak to
           where the line falls within a pixel and to its width), less the dark level */
        b = k < 2 ? 0 : k - 2;
        c = k > SS_PIXELS - 3 ? SS_PIXELS - 1 : k + 2;
        px = st.image + b;
        l = 0;
        do {
            v = *px++;
            if (v > st.bg) l += v - st.bg;
        } while (b++ != c);
        st.sum[a] = l >> t;
        for (c = 0; c < 2; c++) st.u[c][a] = (int16_t)MUL16X8_SHR8(st.k[c], k) + st.r[c];
    }
}

/* Scores the set st.p (its pairs within the tolerance alone): st.t, and st.score 0xFFFF
 * when it is not kept, else Phi / 16 + the misfit in 1/256 of E, st.bits. A leaf. */
static void ss_stray_set(void)
{
    SS_DATA uint16_t v, q, ex, w;
    SS_DATA int16_t u;
    SS_DATA uint8_t i, j, k, t, m;
    t = 0;
    if (st.p[2] == st.p[0]) t = 1;
    else if (st.p[2] == st.p[1]) t = 2;
    else if (st.p[3] == st.p[0]) t = 3;
    else if (st.p[3] == st.p[1]) t = 4;
    st.t = t;
    st.score = 0xFFFF;
    /* both pairs on the same two peaks; four peaks are the paper's five cases of four
       distinct ones (no type 1-4 reading of three of them) */
    if ((t == 1 && st.p[3] == st.p[1]) || (t && st.n == 4)) return;
    /* per axis: eq. 5 (1/256 px^2) and the direction's u^2 (Q16), inside 75 deg */
    v = q = 0;
    for (k = 0; k < 2; k++) {
        i = st.p[2 * k];
        j = st.p[2 * k + 1];
        u = st.s_q4[k] - (int16_t)((uint16_t)(uint8_t)(st.idx[j] - st.idx[i]) << 4);
        m = (uint8_t)(u < 0 ? -u : u);
        v += MUL8(m, m);
        u = st.u[k][i] + st.u[k][j];
        if (u <= -256 || u >= 256) return;
        m = (uint8_t)(u < 0 ? -u : u);
        ex = MUL8(m, m);
        if (ex > SS_STRAY_QMAX || q > SS_STRAY_QMAX - ex) return;
        q += ex;
    }
    if (v > MUL8(st.tol, st.tol)) return;
    /* E = e0 x fall_off: the table interpolated between q = i / 64 and (i + 1) / 64 */
    k = kFallOff[q >> 10];
    k -= (uint8_t)(MUL8(k - kFallOff[(q >> 10) + 1], (uint8_t)(q >> 2)) >> 8);
    ex = MUL16X8_SHR8((uint16_t)st.e0, k);
    /* each pair's dimmer line, a shared peak left out (each pair keeps a line): w the
       x pair's, q the y pair's */
    q = w = 0xFFFF;
    for (k = 0; k < 4; k++) {
        if (k == 2) {
            w = q;
            q = 0xFFFF;
        }
        if (kShared[t] & kPeakBit[k]) continue;
        u = (int16_t)st.sum[st.p[k]];  /* at most 5 x 4095 */
        if ((uint16_t)u < q) q = (uint16_t)u;
    }
    /* q the dimmer pair's, w the brighter pair's */
    if (w < q) {
        u = (int16_t)q;
        q = w;
        w = (uint16_t)u;
    }
    /* among stray peaks, a shared peak (types 1-4: A in 1 and 3, B in 2 and 4) must carry
       two lines: at least 1.25 E in its 5 pixels (up to four peaks there is no other
       reading, and two lines 3 px apart may give less) */
    if (t && st.n > 4 && st.sum[st.p[!(t & 1)]] < ex + (ex >> 2)) return;
    /* its misfit |q - E| / E in Q8, at most SS_STRAY_LO below E, SS_STRAY_HI above */
    i = q < ex ? SS_STRAY_LO : SS_STRAY_HI;
    q = q > ex ? q - ex : ex - q;
    if (q >= ex) return;
    m = 0;
    for (k = 8; k; k--) {  /* restoring division: (q << 8) / ex (q < ex < 2^15) */
        q <<= 1;
        m <<= 1;
        if (q >= ex) {
            q -= ex;
            m |= 1;
        }
    }
    if (m > i) return;
    st.score = (v >> 4) + m;
    /* the brighter pair above 1.125 E: a stray pair on top of a sun pair, or a set mixing
       pairs of two sources */
    if (w > ex + (ex >> 3)) st.score += SS_STRAY_BRIGHT;
    st.bits = kPeakBit[st.p[0]] | kPeakBit[st.p[1]] | kPeakBit[st.p[2]] | kPeakBit[st.p[3]];
}

/* 1 when the pair st.p[2 k], st.p[2 k + 1] is within the spacing tolerance alone (the
   search's pruning; ss_stray_set forms eq. 5). A leaf. */
static uint8_t ss_stray_pair(uint8_t k)
{
    SS_DATA int16_t u;
    u = (int16_t)((uint16_t)(uint8_t)(st.idx[st.p[2 * k + 1]] - st.idx[st.p[2 * k]]) << 4) - st.s_q4[k];
    return u <= st.tol && -u <= st.tol;
}

/* The sets: pass 0 the best kept set (ties: the first), pass 1 its rivals. */
static uint8_t ss_stray_scan(void)
{
    ss_stray_peaks();
    st.best = 0xFFFF;
    st.set = 0;
    for (st.pass = 0; st.pass < 2; st.pass++) {
        for (st.p[0] = 0; st.p[0] < st.n; st.p[0]++)
            for (st.p[1] = st.p[0] + 1; st.p[1] < st.n; st.p[1]++) {
                if (!ss_stray_pair(0)) continue;
                for (st.p[2] = 0; st.p[2] < st.n; st.p[2]++)
                    for (st.p[3] = st.p[2] + 1; st.p[3] < st.n; st.p[3]++) {
                        if (!ss_stray_pair(1)) continue;
                        ss_stray_set();
                        if (st.score == 0xFFFF) continue;
                        if (!st.pass) {
                            if (st.score < st.best) {
                                st.best = st.score;
                                st.phys[0] = st.p[0];
                                st.phys[1] = st.p[1];
                                st.phys[2] = st.p[2];
                                st.phys[3] = st.p[3];
                                st.type = st.t;
                                st.set = st.bits;
                            }
                        } else if (st.score < st.best + SS_STRAY_MARGIN && (st.bits & ~st.set))
                            return SS_FAULT_AMBIGUOUS;
                    }
            }
        if (st.best == 0xFFFF) return SS_FAULT_SPACING;
    }
    return SS_OK;
}

/* *x x scale, rounded (to the nearest, ties up; the spacings, the tolerance, the direction's coefficients: once
   per call) */
static int16_t ss_fix(const SS_XD real_t *x, real_t scale) SS_REENT { return (int16_t)(*x * scale + R(16384.5)) - 16384; }

uint8_t ss_assign_stray(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_peaks_t *pk, const SS_XD ss_params_t *p,
                        const SS_XD ss_derived_t *d, uint16_t sun_q8, uint16_t exposure_us, SS_XD ss_assign_t *out) SS_REENT
{
    real_t inv;
    uint8_t i;
    int16_t t;
    out->type = 255;
    out->phi = 0;
    if (pk->count < 3) return SS_FAULT_FEW_PEAKS;
    st.n = pk->count < SS_MAX_PEAKS ? pk->count : SS_MAX_PEAKS;
    st.image = image;
    st.pk = pk;
    st.bg = bg;
    st.e0 = ((uint32_t)sun_q8 * exposure_us) >> 8;
    /* the spacings and the tolerance in 1/16 px (at most 11 px: Phi stays within 16
       bits); X / (2 h) = (k[0] i) / 2^16 + r[0] / 2^8 at pixel i, Y likewise */
    t = ss_fix(&p->spacing_tol_px, R(16));
    st.tol = t < 0 || t > 176 ? 176 : (uint8_t)t;
    st.s_q4[0] = ss_fix(&d->sx_px, R(16));
    st.s_q4[1] = ss_fix(&d->sy_px, R(16));
    inv = R(128) / p->h;
    st.r[0] = ss_fix(&p->rho_x, inv);
    st.r[1] = ss_fix(&p->rho_y, inv);
    inv *= R(256);
    st.k[0] = (uint16_t)ss_fix(&d->kx, inv);
    st.k[1] = (uint16_t)ss_fix(&d->ky, inv);
    i = ss_stray_scan();
    if (i != SS_OK) return i;
    for (i = 0; i < 4; i++) out->phys[i] = st.phys[i];
    out->type = st.type;
    return SS_OK;
}

/* Parameter index of each line's amplitude, per image type (Table 2): overlapping
 * lines share one amplitude. Positions follow the amplitudes. */
static const SS_CODE uint8_t kAmpIndex[5][4] = {
    {0, 1, 2, 3}, {0, 1, 0, 2}, {0, 1, 1, 2}, {0, 1, 2, 0}, {0, 1, 2, 1},
};

/* The working set of ss_nlsq_iterate. The per-pixel scalars are in direct RAM (its
   SS_DATA locals); the sums and the arrays, read a few times per line (each
   line costs some 4000 clocks of float arithmetic), are in XRAM, so that internal
   RAM keeps room for the stack. it_q is the row Q_n, it_nz the list of its nonzero
   columns (a pixel sees one line, rarely two: two or three of the six columns). */
static SS_XDATA real_t it_q[SS_MAX_PARAMS];
static SS_XDATA real_t it_model, it_rss;
static SS_XDATA real_t it_centre[4], it_amp[4];
/* each line's first pixel and pixel count - 1, tested for every pixel and line; the
   lines that have pixels */
static SS_IDATA uint8_t it_lo[4], it_w[4], it_line[4], it_nz[SS_MAX_PARAMS];

/* Sub-pixel peak position: the vertex of the parabola through the three pixels. */
static real_t ss_vertex(const SS_XD uint16_t *image, uint8_t k) SS_REENT
{
    /* once per line and measurement: XRAM, not the stack of this reentrant function */
    static SS_XDATA real_t l, c, r, den;
    if (k == 0 || k == SS_PIXELS - 1) return (real_t)k;
    l = (real_t)image[k - 1];
    c = (real_t)image[k];
    r = (real_t)image[k + 1];
    den = l - R(2) * c + r;
    if (den >= 0) return (real_t)k;
    return (real_t)k + R(0.5) * (l - r) / den;
}

void ss_nlsq_init(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_peaks_t *pk, const SS_XD ss_assign_t *as,
                  const SS_XD ss_derived_t *d, SS_XD ss_fit_t *fit) SS_REENT
{
    /* once per measurement: XRAM, not the stack of this reentrant function; the line
       positions and the amplitude in ss_nlsq_iterate's it_centre and it_model, which it
       sets before it reads them */
#define pos it_centre
#define v it_model
    static SS_XDATA uint8_t k, other;
    static const SS_CODE uint8_t *SS_XDATA map;
    map = kAmpIndex[as->type];
    fit->type = as->type;
    fit->n_amp = as->type == 0 ? 4 : 3;
    fit->iterations = 0;
    fit->converged = 0;
    fit->rms = 0;
    fit->fit_pixels = 0;
    for (k = 0; k < 4; k++) {
        pos[k] = ss_vertex(image, pk->index[as->phys[k]]);
        fit->amp[k] = 0;
    }
    for (k = 0; k < 4; k++) {
        v = (real_t)pk->value[as->phys[k]];
        /* a physical peak that carries two lines (types 1-4) is brighter than either */
        for (other = 0; other < 4; other++)
            if (other != k && as->phys[other] == as->phys[k]) v = v * R(0.7);
        fit->amp[map[k]] = v;
    }
    /* each pair gives two estimates of its first line: average them */
    fit->mx1 = R(0.5) * (pos[0] + pos[1] - d->sx_px);
    fit->my1 = R(0.5) * (pos[2] + pos[3] - d->sy_px);
    (void)bg;
#undef pos
#undef v
}

/* The normal equations, upper triangle, and the right-hand side (eqs. 19-22). */
/* ss_S: in the scratch XRAM (above), with the assignment's state */
static SS_XDATA real_t ss_T[SS_MAX_PARAMS];
#ifdef __SDCC
/* 1/x for a positive normal float x below 2^126 (the model's denominator, in [0.83,
 * 3.21], and the LU's pivots) without SDCC's __fsdiv (1650 clocks): a seed from a table
 * of 1/m at the midpoints of 256 mantissa intervals (relative error below 2^-9; the
 * table keeps mantissa bits 22-8 of each, 512 B of flash instead of 1 KB, which adds
 * below 2^-15), its exponent set from x's, and one
 * Newton step r (2 - x r), which squares the error: below 4e-6 relative, some 800
 * clocks. The host reference divides (the regression bounds the difference). */
static const SS_CODE uint16_t kRecip[256] = {
    0x7F80, 0x7E82, 0x7D86, 0x7C8C, 0x7B93, 0x7A9D, 0x79A9, 0x78B6, 0x77C5, 0x76D7, 0x75E9, 0x74FE, 0x7414, 0x732D, 0x7246, 0x7162,
    0x707F, 0x6F9E, 0x6EBF, 0x6DE1, 0x6D05, 0x6C2A, 0x6B51, 0x6A79, 0x69A3, 0x68CF, 0x67FC, 0x672A, 0x665A, 0x658C, 0x64BF, 0x63F3,
    0x6329, 0x6260, 0x6198, 0x60D2, 0x600E, 0x5F4A, 0x5E88, 0x5DC7, 0x5D08, 0x5C4A, 0x5B8D, 0x5AD1, 0x5A17, 0x595D, 0x58A5, 0x57EF,
    0x5739, 0x5685, 0x55D2, 0x5520, 0x546F, 0x53BF, 0x5310, 0x5263, 0x51B7, 0x510B, 0x5061, 0x4FB8, 0x4F10, 0x4E69, 0x4DC3, 0x4D1E,
    0x4C7B, 0x4BD8, 0x4B36, 0x4A95, 0x49F5, 0x4956, 0x48B9, 0x481C, 0x4780, 0x46E5, 0x464B, 0x45B2, 0x4519, 0x4482, 0x43EC, 0x4356,
    0x42C1, 0x422E, 0x419B, 0x4109, 0x4078, 0x3FE8, 0x3F58, 0x3EC9, 0x3E3C, 0x3DAF, 0x3D23, 0x3C97, 0x3C0D, 0x3B83, 0x3AFA, 0x3A72,
    0x39EA, 0x3964, 0x38DE, 0x3859, 0x37D4, 0x3751, 0x36CE, 0x364C, 0x35CA, 0x354A, 0x34C9, 0x344A, 0x33CC, 0x334E, 0x32D0, 0x3254,
    0x31D8, 0x315D, 0x30E2, 0x3068, 0x2FEF, 0x2F76, 0x2EFE, 0x2E87, 0x2E11, 0x2D9A, 0x2D25, 0x2CB0, 0x2C3C, 0x2BC8, 0x2B56, 0x2AE3,
    0x2A71, 0x2A00, 0x2990, 0x2920, 0x28B0, 0x2841, 0x27D3, 0x2765, 0x26F8, 0x268B, 0x261F, 0x25B4, 0x2549, 0x24DE, 0x2474, 0x240B,
    0x23A2, 0x233A, 0x22D2, 0x226B, 0x2204, 0x219E, 0x2138, 0x20D3, 0x206E, 0x200A, 0x1FA6, 0x1F42, 0x1EE0, 0x1E7D, 0x1E1B, 0x1DBA,
    0x1D59, 0x1CF8, 0x1C98, 0x1C39, 0x1BDA, 0x1B7B, 0x1B1D, 0x1ABF, 0x1A62, 0x1A05, 0x19A8, 0x194C, 0x18F1, 0x1896, 0x183B, 0x17E1,
    0x1787, 0x172D, 0x16D4, 0x167C, 0x1623, 0x15CB, 0x1574, 0x151D, 0x14C6, 0x1470, 0x141A, 0x13C5, 0x1370, 0x131B, 0x12C6, 0x1272,
    0x121F, 0x11CC, 0x1179, 0x1126, 0x10D4, 0x1082, 0x1031, 0x0FE0, 0x0F8F, 0x0F3F, 0x0EEF, 0x0E9F, 0x0E50, 0x0E01, 0x0DB3, 0x0D64,
    0x0D16, 0x0CC9, 0x0C7C, 0x0C2F, 0x0BE2, 0x0B96, 0x0B4A, 0x0AFE, 0x0AB3, 0x0A68, 0x0A1D, 0x09D3, 0x0989, 0x093F, 0x08F6, 0x08AC,
    0x0864, 0x081B, 0x07D3, 0x078B, 0x0743, 0x06FC, 0x06B5, 0x066E, 0x0628, 0x05E2, 0x059C, 0x0556, 0x0511, 0x04CC, 0x0487, 0x0443,
    0x03FE, 0x03BB, 0x0377, 0x0334, 0x02F0, 0x02AE, 0x026B, 0x0229, 0x01E7, 0x01A5, 0x0163, 0x0122, 0x00E1, 0x00A0, 0x0060, 0x0020,
};

typedef union {
    float f;
    uint8_t b[4];
} ss_fbits;

static real_t ss_recip(real_t x)
{
    /* in XRAM's first page (the medium model's default), so that no float lives in
       a spill location of internal RAM across the calls */
    static ss_fbits r, v;
    uint16_t k;
    uint8_t e;
    v.f = x;
    /* x = 1.m x 2^(E - 127), m's top 8 bits index the table; 1/x = (1/1.m) x 2^(127 - E) */
    k = kRecip[(uint8_t)((v.b[2] << 1) | (v.b[1] >> 7))];
    e = (uint8_t)((v.b[3] << 1) | (v.b[2] >> 7));  /* E */
    /* the table's values are in (0.5, 1): exponent field 126; the result's is 126 + 127
       - E; the seed's mantissa bits 22-8 come from the table, 7-0 are 0 */
    e = (uint8_t)(253 - e);
    r.b[3] = (uint8_t)(e >> 1);
    r.b[2] = (uint8_t)((uint8_t)(k >> 8) | (uint8_t)(e << 7));
    r.b[1] = (uint8_t)k;
    r.b[0] = 0;
    v.f = x * r.f;  /* v is free again: the Newton step's temporary */
    v.f = R(2) - v.f;
    return r.f * v.f;
}
#define SS_RECIP(x) ss_recip(x)
#else
#define SS_RECIP(x) (R(1) / (x))
#endif

/* x / 2, exactly, for a float in XRAM: on SDCC its exponent field less 1 (no float
   call; 0 and denormals, which SDCC's library flushes, stay; a float below 2^-125 would
   come out 0 or denormal, for a position update of no consequence), on the host a
   multiply */
#ifdef __SDCC
#define SS_HALVE(x) \
    do { \
        if (SS_NONZERO(x)) *((SS_XDATA uint16_t *)&(x) + 1) -= 0x0080u; \
    } while (0)
#else
#define SS_HALVE(x) ((x) *= R(0.5))
#endif

/* 1 << k without SDCC's shift loop */
static const SS_CODE uint8_t kBit[8] = {0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80};

#ifdef __SDCC
#pragma restore
#endif
uint8_t ss_nlsq_iterate(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_derived_t *d, real_t tol_px, SS_XD ss_fit_t *fit)
{
    /* the per-pixel locals in direct RAM (the medium model's default is the XRAM page) */
    int16_t lo, hi;
    SS_DATA uint8_t i, j, k, b, np, na, nl, mask, n, nmin, nmax;
    SS_XDATA real_t *SS_DATA srow;
    const SS_CODE uint8_t *SS_DATA map;
    SS_DATA real_t u, w, f;
    real_t inv;
    SS_DATA uint16_t used;
    const SS_XD uint16_t *SS_DATA px;

    map = kAmpIndex[fit->type];
    used = 0;

    na = fit->n_amp;
    np = na + 2;
    it_centre[0] = fit->mx1;
    it_centre[1] = fit->mx1 + d->sx_px;
    it_centre[2] = fit->my1;
    it_centre[3] = fit->my1 + d->sy_px;
    nmin = (uint8_t)(SS_PIXELS - 1);
    nmax = 0;
    nl = 0;
    /* the unit's support, once per iteration */
    f = R(64) - ss_peak.umax;
    w = R(64) + ss_peak.umax;
    for (k = 0; k < 4; k++) {
        /* the pixels with |n - centre| < UMAX: lo = floor(centre - UMAX) + 1,
           hi = floor(centre + UMAX) (+64 makes the int conversion, which truncates,
           a floor: centre > -16 px, see ss_nlsq_init and the divergence test); the
           model's support test w < UMAX^2 decides at the edges */
        lo = (int16_t)(it_centre[k] + f) - 63;
        hi = (int16_t)(it_centre[k] + w) - 64;
        if (lo < 0) lo = 0;
        if (hi > SS_PIXELS - 1) hi = SS_PIXELS - 1;
        if (lo <= hi) {
            it_lo[k] = (uint8_t)lo;
            it_w[k] = (uint8_t)(hi - lo);
            it_line[nl++] = k;
            if ((uint8_t)lo < nmin) nmin = (uint8_t)lo;
            if ((uint8_t)hi > nmax) nmax = (uint8_t)hi;
        }
        it_amp[k] = fit->amp[map[k]];
    }
    for (i = 0; i < np; i++) {
        ss_T[i] = 0;
        for (j = i; j < np; j++) ss_S[i][j] = 0;
    }
    it_rss = 0;

    px = image + nmin;
    n = nmin;
    /* n runs over nmin..nmax in 8 bits (nmax may be 255) */
    for (b = nl; b; b = n++ != nmax, px++) {
        /* mask: the columns of Q_n set so far (a column's first term is stored, not
           added to zero: the same value, one float addition less) */
        mask = 0;
        it_model = 0;
        for (j = 0; j < nl; j++) {
            k = it_line[j];
            if ((uint8_t)(n - it_lo[k]) > it_w[k]) continue;
            /* The unit's rational peak model (eq. 18, ss_peak: ss_derive) at u = n -
               centre, 0 for |u| >= UMAX, w = u^2, t = C4 w + C5, den = t w + 1, and num
               divided by den once for all:
                 I         = K + g,  g = (E w + F) / den
                 dI/du / 2 = u dI/dw = u (E - g s) / den,  s = t + C4 w = d den / dw
               with K = C1 / C4, E = C2 - K C5, F = 1 - K. One reciprocal serves the value
               and the derivative: 8 multiplies, not 11. The position columns carry half
               the derivative (exactly: a power of 2), so their solution is twice the
               update (halved after the solve). */
            u = (real_t)n - it_centre[k];
            w = u * u;
            if (w >= ss_peak.umax2) continue;
            f = ss_peak.c4 * w;
            inv = f + ss_peak.c5;               /* t */
            f = f + inv;                      /* s */
            inv = SS_RECIP(inv * w + R(1));
            w = (ss_peak.e * w + ss_peak.f) * inv;  /* g */
            u = u * (ss_peak.e - w * f) * inv;  /* dI/du / 2 */
            f = ss_peak.k + w;
            if (mask)
                it_model += it_amp[k] * f;
            else
                it_model = it_amp[k] * f;
            i = map[k];
            if (mask & kBit[i]) {
                it_q[i] += f;
            } else {
                it_q[i] = f;
                mask |= kBit[i];
            }
            /* d model / d m = -amp * dI/du (u = tau - m) */
            w = -(it_amp[k] * u);
            i = na + (k >> 1);
            if (mask & kBit[i]) {
                it_q[i] += w;
            } else {
                it_q[i] = w;
                mask |= kBit[i];
            }
        }
        if (!mask) {
            /* no line here: on to the next line's first pixel */
            b = nmax;
            for (j = 0; j < nl; j++) {
                k = it_lo[it_line[j]];
                if (k > n && k < b) b = k;
            }
            if (b > n + 1) {
                px += b - n - 1;
                n = b - 1;
            }
            continue;
        }
        used++;
        w = (real_t)(int16_t)(*px - bg) - it_model; /* dbeta_n */
        it_rss += w * w;
        /* dS_n = Q_n^T Q_n, T += Q_n^T dbeta_n (eq. 22) over the nonzero columns
           only: Q is never stored, zero products are never formed */
        j = 0;
        for (i = 0; mask; i++, mask >>= 1)
            if (mask & 1) it_nz[j++] = i;
        for (k = 0; k < j; k++) {
            i = it_nz[k];
            f = it_q[i];
            if (f == 0) continue;
            ss_T[i] += f * w;
            srow = ss_S[i];
            for (b = k; b < j; b++) srow[it_nz[b]] += f * it_q[it_nz[b]];
        }
    }
    fit->fit_pixels = used;
    fit->rms = used ? SS_SQRT(it_rss / (real_t)used) : 0;
    if (!ss_lu_solve(ss_S, ss_T, np)) return SS_FAULT_SINGULAR;

    for (k = 0; k < na; k++) fit->amp[k] += ss_T[k];
    /* the position columns held dI/du / 2: halve their solution (exactly) */
    srow = ss_T + na;
    SS_HALVE(srow[0]);
    SS_HALVE(srow[1]);
    fit->mx1 += ss_T[na];
    fit->my1 += ss_T[na + 1];
    fit->iterations++;
    for (k = 0; k < na; k++)
        if (fit->amp[k] <= 0) return SS_FAULT_DIVERGED;
    /* the nominal U_MAX whatever the unit's: a guard (a line that far off the array has
       nothing left to fit), which keeps centre > -16 px for the pixel ranges above */
    if (fit->mx1 < R(-PEAK_UMAX) || fit->my1 < R(-PEAK_UMAX) || fit->mx1 + d->sx_px > R(SS_PIXELS - 1 + PEAK_UMAX) ||
        fit->my1 + d->sy_px > R(SS_PIXELS - 1 + PEAK_UMAX))
        return SS_FAULT_DIVERGED;
    fit->converged = ss_abs(ss_T[na]) < tol_px && ss_abs(ss_T[na + 1]) < tol_px;
    return SS_OK;
}

uint8_t ss_lu_solve(SS_XD real_t (*a)[SS_MAX_PARAMS], SS_XD real_t *b, uint8_t n) SS_REENT
{
    /* Gaussian elimination without pivoting on the upper triangle only: S = Q^T Q is
     * symmetric positive definite when Q has full rank, and then needs no pivoting
     * (row swaps would mix rows of very different scale: amplitudes ~1, positions
     * ~amplitude x slope); every reduced matrix stays symmetric, so the multiplier of
     * row i at step k is U[k][i] / U[k][k] and the lower triangle is never formed (35
     * multiply-adds instead of 55 for n = 6; the back substitution is Doolittle's on
     * U). A pivot is judged against its own row's original diagonal: below 1e-6 of
     * it, S is singular (Q has nearly dependent columns); the original diagonal of
     * rows 1.. waits in the unused lower triangle (a[i][0]). Each pivot's reciprocal
     * is formed once, replaces the pivot (nothing reads it after its step) and serves
     * the elimination and the back substitution (n divisions, not 2n). */
    uint8_t i, j, k;
    real_t l, s;
    for (i = 1; i < n; i++) a[i][0] = a[i][i];
    for (k = 0; k < n; k++) {
        s = a[k][k];
        l = a[k][0];  /* the original diagonal (row 0: a[0][0] itself) */
        if (!(s > l * R(1e-6)) || !(l > 0)) return 0;
        a[k][k] = s = SS_RECIP(s);  /* s > 0: a positive normal float */
        for (i = k + 1; i < n; i++) {
            l = a[k][i] * s;
            if (l == 0) continue;
            for (j = i; j < n; j++) a[i][j] -= l * a[k][j];
            b[i] -= l * b[k];
        }
    }
    for (i = n; i-- > 0;) {
        s = b[i];
        for (j = i + 1; j < n; j++) s -= a[i][j] * b[j];
        b[i] = s * a[i][i];
    }
    return 1;
}
#ifdef __SDCC
#pragma noinduction
#endif

/* One pair of lines, the first at *a, the second at *a + s: a line in section 2 (at or
 * above 127.5) lies at its position + seam_px on the array, so the pair's mean *m moves
 * by half of that per line there. */
static void ss_seam_pair(const SS_XD real_t *seam, const SS_XD real_t *a, real_t s, SS_XD real_t *m) SS_REENT
{
    if (SS_SECTION2(*a))
        *m += *seam;
    else if (*a + s >= R(127.5))
        *m += R(0.5) * *seam;
}

void ss_seam_correct(const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, const SS_XD ss_fit_t *fit, SS_XD real_t *m) SS_REENT
{
    if (!SS_NONZERO(p->seam_px)) return;
    ss_seam_pair(&p->seam_px, &fit->mx1, d->sx_px, m);
    ss_seam_pair(&p->seam_px, &fit->my1, d->sy_px, m + 1);
}

uint8_t ss_optics(const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, real_t m_x, real_t m_y, SS_XD real_t *s0) SS_REENT
{
    /* Eq. 15 is implicit in s_z; its solution is s = (X, Y, -h) / |(X, Y, -h)| */
    /* once per measurement: XRAM, not the stack of this reentrant function */
    static SS_XDATA real_t x, y, inv, sx, sy, r2;
    x = d->kx * m_x + p->rho_x;
    y = d->ky * m_y + p->rho_y;
    inv = R(1) / SS_SQRT(x * x + y * y + p->h * p->h);
    sx = x * inv;
    sy = y * inv;
    /* eq. 16: refraction out of the glass and the twist phi into the housing frame */
    s0[0] = -p->n_glass * (d->cphi * sx + d->sphi * sy);
    s0[1] = -p->n_glass * (-d->sphi * sx + d->cphi * sy);
    r2 = R(1) - s0[0] * s0[0] - s0[1] * s0[1];
    if (r2 <= 0) {
        s0[2] = 0;
        return SS_FAULT_FIELD;
    }
    s0[2] = SS_SQRT(r2);
    return SS_OK;
}

#ifndef __SDCC
void ss_process(const SS_XD uint16_t *image, const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, uint16_t sun_q8,
                uint16_t exposure_us, SS_XD ss_result_t *r)
{
    static ss_peaks_t pk;
    static ss_assign_t as;
    static ss_fit_t fit;
    uint8_t e;
    uint16_t top = 0, k;
    for (k = 0; k < SS_PIXELS; k++)
        if (image[k] > top) top = image[k];
    r->type = 255;
    r->iterations = 0;
    r->m_x = r->m_y = r->rms = 0;
    r->s0[0] = r->s0[1] = r->s0[2] = 0;
    r->bg = ss_background(image);
    ss_segment(image, r->bg, top, p->peak_pct, p->dip_pct, &pk);
    r->peaks = pk.count;
    r->peak = pk.peak;
    e = p->reserved & SS_OPT_PAPER ? ss_assign(&pk, d, p->spacing_tol_px, &as)
                                   : ss_assign_stray(image, r->bg, &pk, p, d, sun_q8, exposure_us, &as);
    if (e != SS_OK) {
        r->fault = e;
        return;
    }
    r->type = as.type;
    ss_nlsq_init(image, r->bg, &pk, &as, d, &fit);
    do {
        e = ss_nlsq_iterate(image, r->bg, d, p->tol_px, &fit);
    } while (e == SS_OK && !fit.converged && fit.iterations < p->max_iter);
    r->iterations = fit.iterations;
    r->rms = fit.rms;
    if (e != SS_OK) {
        r->fault = e;
        return;
    }
    r->m_x = fit.mx1 + R(0.5) * d->sx_px;
    r->m_y = fit.my1 + R(0.5) * d->sy_px;
    ss_seam_correct(p, d, &fit, &r->m_x);
    r->fault = ss_optics(p, d, r->m_x, r->m_y, r->s0);
}
#endif
#undef st
#undef ss_S
