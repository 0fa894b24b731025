/* SS-411 image processing (see ss411.h). One file so that SDCC's large model keeps
 * the hot loops' statics together; each step is its own function and stage. */
#include "ss411.h"

#include <math.h>
#include <string.h>

#include "peak_model_coeffs.h"

#ifdef SS_REAL_DOUBLE
#define SS_SQRT(x) sqrt(x)
#define SS_COS(x) cos(x)
#define SS_SIN(x) sin(x)
#define R(x) (x)
#else
#define SS_SQRT(x) sqrtf(x)
#define SS_COS(x) cosf(x)
#define SS_SIN(x) sinf(x)
#define R(x) ((float)(x))
#endif

static real_t ss_abs(real_t x) { return x < 0 ? -x : x; }

const SS_XD ss_peak_t *SS_DATA ss_peak;

/* ss_derive's last step, in a function of its own: when the reentrant ss_derive wrote
   ss_peak itself, sdcdb lost its call stack during start-up (it reported main's exit:
   ctest sdcdb_firmware); why is not understood */
static void ss_use_peak(const SS_XD ss_peak_t *m) { ss_peak = m; }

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
static const SS_CODE ss_peak_t kPeakDefault = {R(PEAK_C2 - PEAK_K * PEAK_C5), R(PEAK_C4), R(PEAK_C5),
                                               R(PEAK_C3 - PEAK_K * PEAK_C6), R(PEAK_K), R(PEAK_UMAX2),
                                               R(PEAK_UMAX), R(PEAK_C1), R(PEAK_C2)};

void ss_default_params(SS_XD ss_params_t *p)
{
    p->peak_pct = 25;
    p->dip_pct = 33;
    p->max_iter = 10;
    p->reserved = 0;
    p->tol_px = R(1e-4);
    p->spacing_tol_px = R(5.0);
    p->h = R(4.0e-3);
    p->rho_x = R(-5.7e-3);
    p->rho_y = R(-5.7e-3);
    p->psi = R(0.785398163397448);
    p->phi = R(0.0);
    p->n_glass = R(1.51);
    p->pitch = R(63.5e-6);
    p->d_x = R(7.5e-4);
    p->d_y = R(2.5e-4);
    p->seam_px = R(0.0);
    memcpy(&p->peak, &kPeakDefault, sizeof(ss_peak_t));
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

#ifndef __SDCC
/* 1 << k */
static const uint8_t kPeakBit[8] = {0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40, 0x80};
/* Stray light (firmware/README.md, "Stray light"; host only). A glint is a dimmer
 * sun-like source: its own four lines match the mask as well as the sun's, and so do
 * sets mixing a pair of each. Up to four peaks: the paper's cases (ss_assign), whose
 * choice must pass the brightness test below. More: every x pair and y pair of stored
 * peaks within the spacing tolerance makes a candidate set (the Table 2 type from the
 * peak the pairs share, if any). A set is kept when its two pairs are about as bright:
 * each pair's dimmer line (a stray line on top brightens a line, never dims it; a shared
 * peak is left out, and must be at least 3/4 of that), the brighter pair at most 1.5
 * (types 1-4: 2) times the dimmer, and when it points inside the field (at most 75 deg
 * off axis). Its brightness is its dimmer pair's line over the cosine of its direction
 * (squared, no square root: lo^2 / cos^2): the sun, whatever its angle, is the
 * brightest source in the field. The brightest set of four distinct peaks is chosen
 * (types 1-4 only when there is none, as the paper considers them only for three
 * peaks). No fix (SS_FAULT_AMBIGUOUS) when
 *  - another set on a peak the chosen one leaves out (not one of its own types 1-4
 *    readings), pointing elsewhere (a mean position 1 px or more away), is within a
 *    factor 1.5 of its brightness, or brighter;
 *  - a peak it leaves out is more than twice its dimmer pair's line (the sun's lines
 *    made no set: what was chosen is stray light);
 *  - its Phi is above SS_STRAY_PHI (a poor fit among stray peaks). */
#define SS_FIELD_COS2 R(0.0669873)  /* cos^2(75 deg) */
#define SS_STRAY_PHI 1024u          /* 4 px^2 in 1/256 px^2 */

/* The candidate set's result (ss_candidate), in integers (the same on the target and the
 * host but for the rounding of the field factor): spacings in 1/16 px, Phi in 1/256
 * px^2, brightness (lo / 8)^2 x 256 / cos^2 (below 2^30). */
static SS_XDATA uint32_t cand_score;
static SS_XDATA uint16_t cand_phi, cand_lo;
static SS_XDATA uint8_t cand_type;
static SS_XDATA uint16_t cand_mx2, cand_my2;  /* sums of the pairs' pixels: 2 m */
static int16_t sx_q4, sy_q4;                 /* the spacings in 1/16 px, rounded */

/* 256 / cos^2 = 256 (1 + q) / (1 - (n^2 - 1) q) of the outside direction at mean positions m_x = mx2 / 2,
 * m_y = my2 / 2 (eqs. 15-16 with (u, w) = (X, Y) / h, q = u^2 + w^2: cos^2 = (1 - (n^2
 * - 1) q) / (1 + q)), at most 3822; 0 beyond 75 deg. */
static uint16_t ss_field(const ss_params_t *p, const ss_derived_t *d, uint16_t mx2, uint16_t my2)
{
    real_t u, w;
    u = (R(0.5) * d->kx * (real_t)mx2 + p->rho_x) / p->h;
    w = (R(0.5) * d->ky * (real_t)my2 + p->rho_y) / p->h;
    u = u * u + w * w;
    w = R(1) - (p->n_glass * p->n_glass - R(1)) * u;
    u = R(1) + u;
    if (w < SS_FIELD_COS2 * u) return 0;
    return (uint16_t)(R(256) * u / w);
}

static uint8_t ss_absdiff8(int16_t x) { return (uint8_t)(x < 0 ? -x : x); }

/* Scores the set A = a, B = b (an x pair), C = c, D = e (a y pair), pairs already within
 * the tolerance: cand_score = 0 when it is rejected, else its brightness; cand_phi =
 * eq. 5, cand_type its Table 2 type. */
static void ss_candidate(const ss_peaks_t *pk, const ss_params_t *p, const ss_derived_t *d, uint16_t tol2, uint8_t a,
                         uint8_t b, uint8_t c, uint8_t e)
{
    uint16_t lo, hi, v;
    uint8_t ax, ay;
    cand_score = 0;
    cand_type = 0;
    if (c == a) cand_type = 1;
    else if (c == b) cand_type = 2;
    else if (e == a) cand_type = 3;
    else if (e == b) cand_type = 4;
    if (cand_type == 1 && e == b) return;  /* both pairs on the same two peaks */
    ax = ss_absdiff8(sx_q4 - (int16_t)((uint16_t)(uint8_t)(pk->index[b] - pk->index[a]) << 4));
    ay = ss_absdiff8(sy_q4 - (int16_t)((uint16_t)(uint8_t)(pk->index[e] - pk->index[c]) << 4));
    cand_phi = MUL8(ax, ax) + MUL8(ay, ay);
    if (cand_phi > tol2) return;
    /* each pair's dimmer line; a shared peak (types 1-4) is left out: its pair's other */
    lo = cand_type == 1 || cand_type == 3 ? pk->value[b] : cand_type == 2 || cand_type == 4 ? pk->value[a]
         : (pk->value[a] < pk->value[b] ? pk->value[a] : pk->value[b]);
    hi = cand_type == 1 || cand_type == 2 ? pk->value[e] : cand_type ? pk->value[c]
         : (pk->value[c] < pk->value[e] ? pk->value[c] : pk->value[e]);
    if (lo > hi) {
        v = lo;
        lo = hi;
        hi = v;
    }
    /* hi <= 1.5 lo (types 1-4: 2 lo); values are 12-bit: no overflow */
    if (cand_type ? hi > 2 * lo : 2 * hi > 3 * lo) return;
    /* a peak that carries two lines is at least 3/4 as bright as one of them */
    if (cand_type && 4 * pk->value[cand_type == 1 || cand_type == 3 ? a : b] < 3 * lo) return;
    cand_lo = lo;
    cand_mx2 = (uint16_t)pk->index[a] + pk->index[b];
    cand_my2 = (uint16_t)pk->index[c] + pk->index[e];
    v = lo >> 3;
    cand_score = (uint32_t)(v * v) * ss_field(p, d, cand_mx2, cand_my2);
}

uint8_t ss_assign_stray(const ss_peaks_t *pk, const ss_params_t *p, const ss_derived_t *d, ss_assign_t *out)
{
    uint8_t xm[SS_MAX_PEAKS], ym[SS_MAX_PEAKS];  /* bit j of xm[i]: (i, j) an x pair */
    uint8_t n, i, j, a, b, c, e, pass, best_set, any0, tol;
    uint16_t best_mx2, best_my2, best_phi, tol2, pick_lo;
    int16_t t;
    uint32_t pick;

    sx_q4 = (int16_t)(d->sx_px * R(16) + R(0.5));
    sy_q4 = (int16_t)(d->sy_px * R(16) + R(0.5));
    /* up to four peaks: the paper's cases (ss_assign) */
    if (pk->count <= 4) {
        if (ss_assign(pk, d, p->spacing_tol_px, out) != SS_OK) return ss_assign(pk, d, p->spacing_tol_px, out);
        /* ... whose choice must pass the brightness test of a candidate (a glint line
           taken for a sun line: a pair far dimmer than the other) */
        sx_q4 = (int16_t)(d->sx_px * R(16) + R(0.5));
        sy_q4 = (int16_t)(d->sy_px * R(16) + R(0.5));
        ss_candidate(pk, p, d, 0xFFFF, out->phys[0], out->phys[1], out->phys[2], out->phys[3]);
        if (cand_score) return SS_OK;
        out->type = 255;
        return SS_FAULT_AMBIGUOUS;
    }
    n = pk->count < SS_MAX_PEAKS ? pk->count : SS_MAX_PEAKS;
    out->type = 255;
    out->phi = 0;
    /* the tolerance in 1/16 px, at most 11 px (Phi stays within 16 bits) */
    tol = p->spacing_tol_px >= R(11) ? 176 : (uint8_t)(p->spacing_tol_px * R(16));
    tol2 = MUL8(tol, tol);
    /* the pairs whose spacing alone is within the tolerance */
    for (i = 0; i < n; i++) {
        xm[i] = ym[i] = 0;
        for (j = i + 1; j < n; j++) {
            t = (int16_t)((uint16_t)(uint8_t)(pk->index[j] - pk->index[i]) << 4);
            if (t - sx_q4 <= tol && sx_q4 - t <= tol) xm[i] |= kPeakBit[j];
            if (t - sy_q4 <= tol && sy_q4 - t <= tol) ym[i] |= kPeakBit[j];
        }
    }
    /* pass 0: is there a set of four distinct peaks (type 0)? The paper considers the
       types 1-4 only when there are three peaks: with one, the types 1-4 readings are
       not candidates. pass 1: the brightest candidate (ties: the smaller Phi, eq. 5).
       pass 2: the rivals (above; 2.25 = 1.5^2 on the squared brightness) */
    any0 = 0;
    pick = 0;
    pick_lo = 0;
    best_phi = 0xFFFF;
    best_mx2 = best_my2 = 0;
    best_set = 0;
    for (pass = 0; pass < 3; pass++) {
        for (a = 0; a < n; a++) {
            for (b = a + 1; b < n; b++) {
                if (!(xm[a] & kPeakBit[b])) continue;
                for (c = 0; c < n; c++) {
                    for (e = c + 1; e < n; e++) {
                        if (!(ym[c] & kPeakBit[e])) continue;
                        ss_candidate(pk, p, d, tol2, a, b, c, e);
                        if (!cand_score) continue;
                        if (pass == 0) {
                            if (!cand_type) any0 = 1;
                        } else if (pass == 1) {
                            if ((!cand_type || !any0) && (cand_score > pick || (cand_score == pick && cand_phi < best_phi))) {
                                pick = cand_score;
                                pick_lo = cand_lo;
                                best_phi = cand_phi;
                                best_mx2 = cand_mx2;
                                best_my2 = cand_my2;
                                out->phys[0] = a;
                                out->phys[1] = b;
                                out->phys[2] = c;
                                out->phys[3] = e;
                                out->type = cand_type;
                            }
                        } else if (2 * cand_score + (cand_score >> 2) >= pick && ((kPeakBit[a] | kPeakBit[b] | kPeakBit[c] | kPeakBit[e]) & ~best_set) &&
                                   (cand_mx2 > best_mx2 + 1 || best_mx2 > cand_mx2 + 1 || cand_my2 > best_my2 + 1 ||
                                    best_my2 > cand_my2 + 1)) {
                            out->type = 255;
                            return SS_FAULT_AMBIGUOUS;
                        }
                    }
                }
            }
        }
        if (pass == 1) {
            if (!pick) return SS_FAULT_SPACING;
            best_set = kPeakBit[out->phys[0]] | kPeakBit[out->phys[1]] | kPeakBit[out->phys[2]] | kPeakBit[out->phys[3]];
        }
    }
    out->phi = (real_t)best_phi * R(1.0 / 256);
    /* a peak the chosen set leaves out, more than twice its dimmer pair's line (the
       sun's lines made no set), or a poor fit among stray peaks */
    for (i = 0; i < n; i++)
        if (!(best_set & kPeakBit[i]) && (pk->value[i] > 2 * pick_lo || best_phi > SS_STRAY_PHI)) {
            out->type = 255;
            return SS_FAULT_AMBIGUOUS;
        }
    return SS_OK;
}

#endif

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
static SS_XDATA real_t ss_S[SS_MAX_PARAMS][SS_MAX_PARAMS];
static SS_XDATA real_t ss_T[SS_MAX_PARAMS];
#ifdef __SDCC
/* 1/x for a positive normal float x below 2^126 (the model's denominator, in [0.83,
 * 3.21], and the LU's pivots) without SDCC's __fsdiv (1650 clocks): a seed from a table
 * of 1/m at the midpoints of 256
 * mantissa intervals (relative error below 2^-9), its exponent set from x's, and one
 * Newton step r (2 - x r), which squares the error: below 4e-6 relative, some 800
 * clocks. The host reference divides (the regression bounds the difference). */
static const SS_CODE float kRecip[256] = {
    9.980506897e-01f, 9.941747785e-01f, 9.903288484e-01f, 9.865125418e-01f, 9.827255011e-01f, 9.789674878e-01f, 9.752380848e-01f, 9.715369940e-01f,
    9.678639174e-01f, 9.642184377e-01f, 9.606003761e-01f, 9.570093751e-01f, 9.534450769e-01f, 9.499072433e-01f, 9.463955760e-01f, 9.429097772e-01f,
    9.394495487e-01f, 9.360146523e-01f, 9.326047301e-01f, 9.292196035e-01f, 9.258589745e-01f, 9.225225449e-01f, 9.192100763e-01f, 9.159212708e-01f,
    9.126559496e-01f, 9.094138741e-01f, 9.061946869e-01f, 9.029982090e-01f, 8.998242617e-01f, 8.966724873e-01f, 8.935427666e-01f, 8.904348016e-01f,
    8.873483539e-01f, 8.842832446e-01f, 8.812392354e-01f, 8.782161474e-01f, 8.752136827e-01f, 8.722316623e-01f, 8.692699671e-01f, 8.663282394e-01f,
    8.634064198e-01f, 8.605042100e-01f, 8.576214314e-01f, 8.547579050e-01f, 8.519134521e-01f, 8.490878940e-01f, 8.462809920e-01f, 8.434925675e-01f,
    8.407225013e-01f, 8.379705548e-01f, 8.352365494e-01f, 8.325203061e-01f, 8.298217058e-01f, 8.271405697e-01f, 8.244766593e-01f, 8.218298554e-01f,
    8.191999793e-01f, 8.165869117e-01f, 8.139904737e-01f, 8.114104867e-01f, 8.088467717e-01f, 8.062992096e-01f, 8.037676811e-01f, 8.012519479e-01f,
    7.987519503e-01f, 7.962675095e-01f, 7.937984467e-01f, 7.913446426e-01f, 7.889060378e-01f, 7.864823341e-01f, 7.840735316e-01f, 7.816793919e-01f,
    7.792998552e-01f, 7.769347429e-01f, 7.745839357e-01f, 7.722473741e-01f, 7.699248195e-01f, 7.676162124e-01f, 7.653213739e-01f, 7.630402446e-01f,
    7.607726455e-01f, 7.585185170e-01f, 7.562776804e-01f, 7.540500760e-01f, 7.518355250e-01f, 7.496339679e-01f, 7.474452257e-01f, 7.452692986e-01f,
    7.431059480e-01f, 7.409551144e-01f, 7.388167381e-01f, 7.366906404e-01f, 7.345767617e-01f, 7.324749827e-01f, 7.303851843e-01f, 7.283072472e-01f,
    7.262411118e-01f, 7.241867185e-01f, 7.221438885e-01f, 7.201125026e-01f, 7.180925608e-01f, 7.160839438e-01f, 7.140864730e-01f, 7.121001482e-01f,
    7.101248503e-01f, 7.081604600e-01f, 7.062069178e-01f, 7.042641044e-01f, 7.023319602e-01f, 7.004104257e-01f, 6.984993219e-01f, 6.965986490e-01f,
    6.947082877e-01f, 6.928281188e-01f, 6.909581423e-01f, 6.890982389e-01f, 6.872483492e-01f, 6.854082942e-01f, 6.835781336e-01f, 6.817576289e-01f,
    6.799468994e-01f, 6.781457067e-01f, 6.763540506e-01f, 6.745718122e-01f, 6.727989316e-01f, 6.710354090e-01f, 6.692810655e-01f, 6.675358415e-01f,
    6.657997370e-01f, 6.640726328e-01f, 6.623544693e-01f, 6.606451869e-01f, 6.589446664e-01f, 6.572529078e-01f, 6.555697918e-01f, 6.538952589e-01f,
    6.522293091e-01f, 6.505717635e-01f, 6.489226818e-01f, 6.472819448e-01f, 6.456494331e-01f, 6.440251470e-01f, 6.424090266e-01f, 6.408010125e-01f,
    6.392009854e-01f, 6.376089454e-01f, 6.360248327e-01f, 6.344485879e-01f, 6.328800917e-01f, 6.313193440e-01f, 6.297662854e-01f, 6.282208562e-01f,
    6.266829967e-01f, 6.251526475e-01f, 6.236297488e-01f, 6.221142411e-01f, 6.206060648e-01f, 6.191052198e-01f, 6.176115870e-01f, 6.161251664e-01f,
    6.146458387e-01f, 6.131736636e-01f, 6.117084622e-01f, 6.102502942e-01f, 6.087990403e-01f, 6.073547006e-01f, 6.059171557e-01f, 6.044864058e-01f,
    6.030624509e-01f, 6.016451120e-01f, 6.002344489e-01f, 5.988304019e-01f, 5.974329114e-01f, 5.960419178e-01f, 5.946573615e-01f, 5.932792425e-01f,
    5.919075012e-01f, 5.905420780e-01f, 5.891829729e-01f, 5.878300667e-01f, 5.864834189e-01f, 5.851428509e-01f, 5.838084221e-01f, 5.824800730e-01f,
    5.811578035e-01f, 5.798414350e-01f, 5.785310864e-01f, 5.772265792e-01f, 5.759280324e-01f, 5.746352673e-01f, 5.733482838e-01f, 5.720670223e-01f,
    5.707915425e-01f, 5.695216656e-01f, 5.682575107e-01f, 5.669988990e-01f, 5.657458305e-01f, 5.644983649e-01f, 5.632563233e-01f, 5.620197654e-01f,
    5.607886314e-01f, 5.595628619e-01f, 5.583423972e-01f, 5.571272969e-01f, 5.559175014e-01f, 5.547128916e-01f, 5.535135269e-01f, 5.523192883e-01f,
    5.511302352e-01f, 5.499463081e-01f, 5.487673879e-01f, 5.475935936e-01f, 5.464247465e-01f, 5.452609062e-01f, 5.441020131e-01f, 5.429480672e-01f,
    5.417989492e-01f, 5.406547189e-01f, 5.395152569e-01f, 5.383806229e-01f, 5.372507572e-01f, 5.361256599e-01f, 5.350052118e-01f, 5.338894725e-01f,
    5.327783823e-01f, 5.316718817e-01f, 5.305699706e-01f, 5.294725895e-01f, 5.283797979e-01f, 5.272914767e-01f, 5.262076259e-01f, 5.251281857e-01f,
    5.240532160e-01f, 5.229826570e-01f, 5.219163895e-01f, 5.208545327e-01f, 5.197969675e-01f, 5.187436938e-01f, 5.176946521e-01f, 5.166498423e-01f,
    5.156092644e-01f, 5.145728588e-01f, 5.135406256e-01f, 5.125125051e-01f, 5.114884973e-01f, 5.104686022e-01f, 5.094527602e-01f, 5.084409118e-01f,
    5.074331164e-01f, 5.064292550e-01f, 5.054294467e-01f, 5.044335127e-01f, 5.034415126e-01f, 5.024533868e-01f, 5.014691353e-01f, 5.004887581e-01f,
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
    uint8_t e;
    v.f = x;
    /* x = 1.m x 2^(E - 127), m's top 8 bits index the table; 1/x = (1/1.m) x 2^(127 - E) */
    r.f = kRecip[(uint8_t)((v.b[2] << 1) | (v.b[1] >> 7))];
    e = (uint8_t)((v.b[3] << 1) | (v.b[2] >> 7));  /* E */
    /* the table's values are in (0.5, 1]: exponent field 126 (or 127 for 1.0, never
       at a midpoint); the result's is 126 + 127 - E */
    e = (uint8_t)(253 - e);
    r.b[3] = (uint8_t)(e >> 1);
    r.b[2] = (uint8_t)((r.b[2] & 0x7F) | (uint8_t)(e << 7));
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
    f = R(64) - ss_peak->umax;
    w = R(64) + ss_peak->umax;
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
            /* The unit's rational peak model (eq. 18, *ss_peak: ss_derive) at u = n -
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
            if (w >= ss_peak->umax2) continue;
            f = ss_peak->c4 * w;
            inv = f + ss_peak->c5;               /* t */
            f = f + inv;                      /* s */
            inv = SS_RECIP(inv * w + R(1));
            w = (ss_peak->e * w + ss_peak->f) * inv;  /* g */
            u = u * (ss_peak->e - w * f) * inv;  /* dI/du / 2 */
            f = ss_peak->k + w;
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
void ss_process(const SS_XD uint16_t *image, const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, SS_XD ss_result_t *r)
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
    e = p->reserved & SS_OPT_STRAY ? ss_assign_stray(&pk, p, d, &as) : ss_assign(&pk, d, p->spacing_tol_px, &as);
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
