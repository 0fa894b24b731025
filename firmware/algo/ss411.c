/* SS-411 image processing (see ss411.h). One file so that SDCC's large model keeps
 * the hot loops' statics together; each step is its own function and stage. */
#include "ss411.h"

#include <math.h>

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
}

uint16_t ss_background(const SS_XD uint16_t *image)
{
    uint16_t best = 0xFFFF;
    uint8_t b, k;
    for (b = 0; b < SS_PIXELS / 8; b++) {
        uint16_t sum = 0;  /* 8 x 4095 fits */
        const SS_XD uint16_t *q = image + (uint16_t)b * 8;
        for (k = 0; k < 8; k++) sum += q[k];
        sum = (sum + 4) >> 3;
        if (sum < best) best = sum;
    }
    return best;
}

/* The paper's state machine: pixel k is a physical peak when image[k] is above the
 * threshold and is the greatest value since the start of the image or the last dip,
 * a dip being a drop of at least dip_pct % below that greatest value. A peak needs a
 * dip on both sides (the image's ends count as dips): the lowest value between the
 * previous dip and the maximum must be below the dip level too, so that the falling
 * flank of one peak never yields another. A peak is recorded at the dip that ends it
 * (or at the end of the image). */
void ss_segment(const SS_XD uint16_t *image, uint16_t bg, uint8_t peak_pct, uint8_t dip_pct, SS_XD ss_peaks_t *out)
{
    uint16_t peak = 0, thr, vmax, dip_level, run_min, before, keep_q8;
    uint8_t imax = 0, stale;
    uint16_t k;
    uint8_t n = 0;

    for (k = 0; k < SS_PIXELS; k++) {
        uint16_t v = image[k] > bg ? image[k] - bg : 0;
        if (v > peak) peak = v;
    }
    out->peak = peak;
    thr = (uint16_t)(((uint32_t)peak * peak_pct + 99) / 100);
    if (thr == 0) thr = 1;

    /* the dip level is vmax x (100 - dip_pct) %, in 8.8 fixed point (the same integer
       arithmetic on the target and the host), computed only when a falling pixel
       needs it after vmax changed: no division per pixel */
    keep_q8 = (uint16_t)(((100u - dip_pct) * 256u + 50u) / 100u);
    vmax = 0;
    dip_level = 0;
    stale = 0;
    run_min = 0;   /* the start of the image is a dip */
    before = 0;    /* lowest value before the current maximum */
    for (k = 0; k < SS_PIXELS; k++) {
        uint16_t v = image[k] > bg ? image[k] - bg : 0;
        if (v < run_min) run_min = v;
        if (v > vmax) {
            vmax = v;
            imax = (uint8_t)k;
            before = run_min;
            stale = 1;
            continue;
        }
        if (v == vmax) continue;
        if (stale) {
            dip_level = (uint16_t)(((uint32_t)vmax * keep_q8) >> 8);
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
            imax = (uint8_t)k;
            run_min = v;
            before = v;
            stale = 1;
        }
    }
    if (stale) dip_level = (uint16_t)(((uint32_t)vmax * keep_q8) >> 8);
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

/* Parameter index of each line's amplitude, per image type (Table 2): overlapping
 * lines share one amplitude. Positions follow the amplitudes. */
static const SS_CODE uint8_t kAmpIndex[5][4] = {
    {0, 1, 2, 3}, {0, 1, 0, 2}, {0, 1, 1, 2}, {0, 1, 2, 0}, {0, 1, 2, 1},
};

/* Sub-pixel peak position: the vertex of the parabola through the three pixels. */
static real_t ss_vertex(const SS_XD uint16_t *image, uint8_t k) SS_REENT
{
    real_t l, c, r, den;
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
    real_t pos[4];
    uint8_t k;
    const SS_CODE uint8_t *map = kAmpIndex[as->type];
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
        real_t v = (real_t)pk->value[as->phys[k]];
        uint8_t other;
        /* a physical peak that carries two lines (types 1-4) is brighter than either */
        for (other = 0; other < 4; other++)
            if (other != k && as->phys[other] == as->phys[k]) v = v * R(0.7);
        fit->amp[map[k]] = v;
    }
    /* each pair gives two estimates of its first line: average them */
    fit->mx1 = R(0.5) * (pos[0] + pos[1] - d->sx_px);
    fit->my1 = R(0.5) * (pos[2] + pos[3] - d->sy_px);
    (void)bg;
}

uint8_t ss_model(real_t u, SS_XD real_t *f, SS_XD real_t *df)
{
    real_t w = u * u, num, den, inv, dnum, dden, g;
    if (w >= R(PEAK_UMAX2)) {
        *f = 0;
        *df = 0;
        return 0;
    }
    num = (R(PEAK_C1) * w + R(PEAK_C2)) * w + R(PEAK_C3);
    den = (R(PEAK_C4) * w + R(PEAK_C5)) * w + R(PEAK_C6);
    inv = R(1) / den;
    g = num * inv;
    dnum = R(2 * PEAK_C1) * w + R(PEAK_C2);
    dden = R(2 * PEAK_C4) * w + R(PEAK_C5);
    *f = g;
    /* d/du = 2u d/dw, d/dw (num/den) = (dnum - g dden) / den */
    *df = R(2) * u * (dnum - g * dden) * inv;
    return 1;
}

/* The normal equations, upper triangle, and the right-hand side (eqs. 19-22). */
static real_t ss_S[SS_MAX_PARAMS][SS_MAX_PARAMS];
static real_t ss_T[SS_MAX_PARAMS];

uint8_t ss_nlsq_iterate(const SS_XD uint16_t *image, uint16_t bg, const SS_XD ss_derived_t *d, real_t tol_px, SS_XD ss_fit_t *fit)
{
    real_t centre[4], amp_of[4], q[SS_MAX_PARAMS];
    int16_t lo[4], hi[4], nmin, nmax, n;
    uint8_t i, j, k, np, na;
    const SS_CODE uint8_t *map = kAmpIndex[fit->type];
    real_t rss = 0;
    uint16_t used = 0;

    na = fit->n_amp;
    np = na + 2;
    centre[0] = fit->mx1;
    centre[1] = fit->mx1 + d->sx_px;
    centre[2] = fit->my1;
    centre[3] = fit->my1 + d->sy_px;
    nmin = SS_PIXELS;
    nmax = -1;
    for (k = 0; k < 4; k++) {
        /* pixels with |n - centre| < UMAX; the int conversion truncates toward zero,
           so widen by one and let ss_model decide at the edges */
        lo[k] = (int16_t)(centre[k] - R(PEAK_UMAX)) - 1;
        hi[k] = (int16_t)(centre[k] + R(PEAK_UMAX)) + 1;
        if (lo[k] < 0) lo[k] = 0;
        if (hi[k] > SS_PIXELS - 1) hi[k] = SS_PIXELS - 1;
        if (lo[k] < nmin) nmin = lo[k];
        if (hi[k] > nmax) nmax = hi[k];
        amp_of[k] = fit->amp[map[k]];
    }
    for (i = 0; i < np; i++) {
        ss_T[i] = 0;
        for (j = i; j < np; j++) ss_S[i][j] = 0;
    }

    for (n = nmin; n <= nmax; n++) {
        real_t model = 0, dbeta, f, df;
        uint8_t any = 0;
        for (k = 0; k < np; k++) q[k] = 0;
        for (k = 0; k < 4; k++) {
            if (n < lo[k] || n > hi[k]) continue;
            if (!ss_model((real_t)n - centre[k], &f, &df)) continue;
            any = 1;
            model += amp_of[k] * f;
            q[map[k]] += f;
            /* d model / d m = -amp * dI/du (u = tau - m) */
            q[na + (k >> 1)] -= amp_of[k] * df;
        }
        if (!any) continue;
        used++;
        dbeta = (real_t)(int16_t)(image[n] - bg) - model;
        rss += dbeta * dbeta;
        /* dS_n = Q_n^T Q_n, T += Q_n^T dbeta_n (eq. 22): Q is never stored */
        for (i = 0; i < np; i++) {
            real_t qi = q[i];
            if (qi == 0) continue;
            ss_T[i] += qi * dbeta;
            for (j = i; j < np; j++) ss_S[i][j] += qi * q[j];
        }
    }
    fit->fit_pixels = used;
    fit->rms = used ? SS_SQRT(rss / (real_t)used) : 0;
    for (i = 1; i < np; i++)
        for (j = 0; j < i; j++) ss_S[i][j] = ss_S[j][i];
    if (!ss_lu_solve(ss_S, ss_T, np)) return SS_FAULT_SINGULAR;

    for (k = 0; k < na; k++) fit->amp[k] += ss_T[k];
    fit->mx1 += ss_T[na];
    fit->my1 += ss_T[na + 1];
    fit->iterations++;
    for (k = 0; k < na; k++)
        if (fit->amp[k] <= 0) return SS_FAULT_DIVERGED;
    if (fit->mx1 < R(-PEAK_UMAX) || fit->my1 < R(-PEAK_UMAX) || fit->mx1 + d->sx_px > R(SS_PIXELS - 1 + PEAK_UMAX) ||
        fit->my1 + d->sy_px > R(SS_PIXELS - 1 + PEAK_UMAX))
        return SS_FAULT_DIVERGED;
    fit->converged = ss_abs(ss_T[na]) < tol_px && ss_abs(ss_T[na + 1]) < tol_px;
    return SS_OK;
}

uint8_t ss_lu_solve(SS_XD real_t (*a)[SS_MAX_PARAMS], SS_XD real_t *b, uint8_t n) SS_REENT
{
    /* Doolittle LU without pivoting: S = Q^T Q is symmetric positive definite when Q
     * has full rank, and then needs none (row swaps would mix rows of very different
     * scale: amplitudes ~1, positions ~amplitude x slope). A pivot is judged against
     * its own row's original diagonal: below 1e-6 of it, S is singular (Q has nearly
     * dependent columns). */
    uint8_t i, j, k;
    real_t diag[SS_MAX_PARAMS];
    for (i = 0; i < n; i++) diag[i] = a[i][i];
    for (k = 0; k < n; k++) {
        real_t piv = a[k][k], inv;
        if (!(piv > diag[k] * R(1e-6)) || !(diag[k] > 0)) return 0;
        inv = R(1) / piv;
        for (i = k + 1; i < n; i++) {
            real_t l = a[i][k] * inv;
            if (l == 0) continue;
            a[i][k] = l;
            for (j = k + 1; j < n; j++) a[i][j] -= l * a[k][j];
            b[i] -= l * b[k];
        }
    }
    for (i = n; i-- > 0;) {
        real_t s = b[i];
        for (j = i + 1; j < n; j++) s -= a[i][j] * b[j];
        b[i] = s / a[i][i];
    }
    return 1;
}

uint8_t ss_optics(const SS_XD ss_params_t *p, const SS_XD ss_derived_t *d, real_t m_x, real_t m_y, SS_XD real_t *s0) SS_REENT
{
    /* Eq. 15 is implicit in s_z; its solution is s = (X, Y, -h) / |(X, Y, -h)| */
    real_t x = d->kx * m_x + p->rho_x;
    real_t y = d->ky * m_y + p->rho_y;
    real_t inv = R(1) / SS_SQRT(x * x + y * y + p->h * p->h);
    real_t sx = x * inv, sy = y * inv, r2;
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
    r->type = 255;
    r->iterations = 0;
    r->m_x = r->m_y = r->rms = 0;
    r->s0[0] = r->s0[1] = r->s0[2] = 0;
    r->bg = ss_background(image);
    ss_segment(image, r->bg, p->peak_pct, p->dip_pct, &pk);
    r->peaks = pk.count;
    r->peak = pk.peak;
    e = ss_assign(&pk, d, p->spacing_tol_px, &as);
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
    r->fault = ss_optics(p, d, r->m_x, r->m_y, r->s0);
}
#endif
