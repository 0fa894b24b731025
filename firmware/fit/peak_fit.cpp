// The eq. 18 peak-model fit: Levenberg-Marquardt, the support search, the board's samples
// and the generated header. See peak_fit.h for the model and its derivative.
#include "peak_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace iss::peakfit {

// ---------------------------------------------------------------- the model

double PeakModel::value(double u) const {
    const double v = u * u;
    if (!(v < umax * umax)) return 0.0;
    return numerator(v) / denominator(v);
}

std::array<double, 3> PeakModel::derivative_coeffs() const {
    return {2 * (c[1] * c[5] - c[2] * c[4]), 4 * (c[0] * c[5] - c[2] * c[3]), 2 * (c[0] * c[4] - c[1] * c[3])};
}

double PeakModel::derivative(double u) const {
    const double v = u * u;
    if (!(v < umax * umax)) return 0.0;
    const auto d = derivative_coeffs();
    const double den = denominator(v);
    return u * ((d[2] * v + d[1]) * v + d[0]) / (den * den);
}

PeakModel PeakModel::rounded_to_float() const {
    PeakModel m = *this;
    for (double& x : m.c) x = static_cast<float>(x);
    m.umax = static_cast<float>(umax);
    return m;
}

bool denominator_positive(const PeakModel& m) {
    const double a = m.c[3], b = m.c[4], c = m.c[5];
    if (!(c > 0) || a < 0) return false;
    if (a == 0) return b >= 0;
    if (b >= 0) return true;
    return c - b * b / (4 * a) > 0;  // the minimum, at v = -b / (2a) > 0
}

bool numerator_positive_inside(const PeakModel& m) {
    const double a = m.c[0], b = m.c[1], c = m.c[2];
    if (!(c > 0)) return false;
    const double v_end = m.umax * m.umax;
    // The smallest positive root of a v^2 + b v + c must not be inside [0, v_end) (a root
    // at v_end itself, the fit's construction, is allowed to rounding).
    double first = std::numeric_limits<double>::infinity();
    if (a == 0) {
        if (b < 0) first = -c / b;
    } else {
        const double disc = b * b - 4 * a * c;
        if (disc >= 0) {
            const double sq = std::sqrt(disc);
            // Stable roots: q = -(b + sign(b) sq) / 2, roots q / a and c / q.
            const double q = -0.5 * (b + (b >= 0 ? sq : -sq));
            for (double r : {q / a, q != 0 ? c / q : std::numeric_limits<double>::infinity()})
                if (r > 0) first = std::min(first, r);
        }
    }
    return first >= v_end * (1 - 1e-6);
}

// ---------------------------------------------------------------- Levenberg-Marquardt

bool solve_spd(std::vector<std::vector<double>> a, std::vector<double>& b) {
    const size_t n = b.size();
    for (size_t j = 0; j < n; ++j) {
        double d = a[j][j];
        for (size_t k = 0; k < j; ++k) d -= a[j][k] * a[j][k];
        if (!(d > 0)) return false;
        a[j][j] = std::sqrt(d);
        for (size_t i = j + 1; i < n; ++i) {
            double s = a[i][j];
            for (size_t k = 0; k < j; ++k) s -= a[i][k] * a[j][k];
            a[i][j] = s / a[j][j];
        }
    }
    for (size_t i = 0; i < n; ++i) {  // L y = b
        for (size_t k = 0; k < i; ++k) b[i] -= a[i][k] * b[k];
        b[i] /= a[i][i];
    }
    for (size_t i = n; i-- > 0;) {  // L^T x = y
        for (size_t k = i + 1; k < n; ++k) b[i] -= a[k][i] * b[k];
        b[i] /= a[i][i];
    }
    return true;
}

namespace {
// Golden-section search of f on [a, b] until the bracket is below max(abs_tol, rel_tol |b|);
// the callers keep their best point themselves (f records it).
template <class F>
void golden_section(F&& f, double a, double b, double abs_tol, double rel_tol) {
    const double g = (std::sqrt(5.0) - 1) / 2;
    double x1 = b - g * (b - a), x2 = a + g * (b - a);
    double f1 = f(x1), f2 = f(x2);
    while (b - a > std::max(abs_tol, rel_tol * std::abs(b))) {
        if (f1 < f2) {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
}
}  // namespace

namespace {
double half_sum_squares(const std::vector<double>& r) {
    double s = 0;
    for (double x : r) s += x * x;
    return s / 2;
}
}  // namespace

LmResult levenberg_marquardt(const ResidualFn& f, std::vector<double> p0, const AcceptFn& accept, const LmOptions& opt) {
    LmResult res;
    res.p = std::move(p0);
    const size_t n = res.p.size();
    std::vector<double> r, rt;
    std::vector<std::vector<double>> jac;
    f(res.p, r, &jac);
    res.cost = half_sum_squares(r);
    double lambda = opt.lambda0;
    constexpr double kLambdaMax = 1e16;
    for (res.iterations = 0; res.iterations < opt.max_iterations; ++res.iterations) {
        if (res.cost == 0) {
            res.converged = true;
            break;
        }
        // Normal equations A = J^T J, g = J^T r.
        std::vector<std::vector<double>> a(n, std::vector<double>(n, 0.0));
        std::vector<double> g(n, 0.0);
        for (size_t i = 0; i < r.size(); ++i)
            for (size_t j = 0; j < n; ++j) {
                g[j] += jac[i][j] * r[i];
                for (size_t k = 0; k <= j; ++k) a[j][k] += jac[i][j] * jac[i][k];
            }
        for (size_t j = 0; j < n; ++j)
            for (size_t k = 0; k < j; ++k) a[k][j] = a[j][k];
        bool stepped = false, small = false;
        while (lambda < kLambdaMax) {
            std::vector<std::vector<double>> m = a;
            for (size_t j = 0; j < n; ++j) m[j][j] += lambda * std::max(a[j][j], 1e-30);
            std::vector<double> delta(n);
            for (size_t j = 0; j < n; ++j) delta[j] = -g[j];
            if (!solve_spd(m, delta)) {
                lambda *= 10;
                continue;
            }
            std::vector<double> pt = res.p;
            double step2 = 0, p2 = 0;
            for (size_t j = 0; j < n; ++j) {
                pt[j] += delta[j];
                step2 += delta[j] * delta[j];
                p2 += res.p[j] * res.p[j];
            }
            if (accept && !accept(pt)) {
                lambda *= 10;
                continue;
            }
            f(pt, rt, nullptr);
            const double ct = half_sum_squares(rt);
            if (ct < res.cost) {
                small = res.cost - ct <= opt.tolerance * res.cost || step2 <= opt.tolerance * opt.tolerance * (p2 + 1e-300);
                res.p = std::move(pt);
                res.cost = ct;
                lambda = std::max(lambda / 10, 1e-12);
                stepped = true;
                break;
            }
            lambda *= 10;
        }
        if (!stepped) {  // no downhill step at any damping: a minimum (to rounding)
            res.converged = true;
            break;
        }
        f(res.p, r, &jac);
        if (small) {
            res.converged = true;
            ++res.iterations;
            break;
        }
    }
    return res;
}

// ---------------------------------------------------------------- the model fit

namespace {

// c1 of a model with c3 = 1 whose numerator vanishes at u = umax.
double root_c1(double c2, double umax) {
    const double v = umax * umax;
    return -(1 + c2 * v) / (v * v);
}

PeakModel fixed_model(const std::vector<double>& p, double umax) {
    PeakModel m;
    m.umax = umax;
    m.c = {root_c1(p[0], umax), p[0], 1.0, p[1], p[2], 1.0};
    return m;
}

bool model_ok(const PeakModel& m) { return denominator_positive(m) && numerator_positive_inside(m); }

double weighted_cost(const PeakModel& m, const std::vector<Sample>& s) {
    double sum = 0;
    for (const Sample& x : s) {
        const double e = m.value(x.u) - x.y;
        sum += x.weight * e * e;
    }
    return sum;
}

// The offset where the samples first fall to half of the first (u = 0) sample.
double half_maximum_u(const std::vector<Sample>& s) {
    std::vector<Sample> sorted = s;
    std::sort(sorted.begin(), sorted.end(), [](const Sample& a, const Sample& b) { return std::abs(a.u) < std::abs(b.u); });
    if (sorted.empty()) return 1.0;
    const double half = sorted.front().y / 2;
    for (size_t i = 1; i < sorted.size(); ++i) {
        const double u0 = std::abs(sorted[i - 1].u), u1 = std::abs(sorted[i].u);
        if (sorted[i].y <= half && sorted[i - 1].y > half && u1 > u0)
            return u0 + (u1 - u0) * (sorted[i - 1].y - half) / (sorted[i - 1].y - sorted[i].y);
    }
    return std::abs(sorted.back().u) / 2;
}

}  // namespace

FitOutcome fit_fixed_support(const std::vector<Sample>& s, double umax, const PeakModel* start) {
    const double vmax = umax * umax;
    const ResidualFn f = [&](const std::vector<double>& p, std::vector<double>& r, std::vector<std::vector<double>>* jac) {
        const PeakModel m = fixed_model(p, umax);
        r.resize(s.size());
        if (jac) jac->assign(s.size(), std::vector<double>(3, 0.0));
        for (size_t i = 0; i < s.size(); ++i) {
            const double w = std::sqrt(s[i].weight), v = s[i].u * s[i].u;
            if (!(v < vmax)) {
                r[i] = -w * s[i].y;
                continue;
            }
            const double num = m.numerator(v), den = m.denominator(v);
            r[i] = w * (num / den - s[i].y);
            if (jac) {
                // dN/dc2 with c1 tied to c2: v + v^2 dc1/dc2 = v (1 - v / umax^2).
                (*jac)[i][0] = w * v * (1 - v / vmax) / den;
                (*jac)[i][1] = -w * num * v * v / (den * den);
                (*jac)[i][2] = -w * num * v / (den * den);
            }
        }
    };
    const AcceptFn ok = [&](const std::vector<double>& p) { return model_ok(fixed_model(p, umax)); };

    // Starting points: the caller's, a flat top 1 - (v / vmax)^2 over 1 + c4 v^2 and a
    // Lorentzian-like 1 + c5 v, each through the half maximum.
    std::vector<std::vector<double>> starts;
    if (start) starts.push_back({start->c[1], start->c[3], start->c[4]});
    const double uh = std::min(half_maximum_u(s), 0.8 * umax), vh = uh * uh;
    const double n_half = 1 - (vh / vmax) * (vh / vmax);
    starts.push_back({0.0, std::max((2 * n_half - 1) / (vh * vh), 1e-6), 0.0});
    starts.push_back({0.0, 0.0, std::max((2 * n_half - 1) / vh, 1e-6)});

    FitOutcome best;
    best.cost = std::numeric_limits<double>::infinity();
    for (const auto& p0 : starts) {
        if (!ok(p0)) continue;
        const LmResult lm = levenberg_marquardt(f, p0, ok);
        const PeakModel m = fixed_model(lm.p, umax);
        const double cost = weighted_cost(m, s);
        if (cost < best.cost) best = {m, cost, true};
    }
    return best;
}

FitOutcome fit_free(const std::vector<Sample>& s, double umax, const PeakModel& start) {
    const double vmax = umax * umax;
    auto model_of = [&](const std::vector<double>& p) {
        PeakModel m;
        m.umax = umax;
        m.c = {p[0], p[1], 1.0, p[2], p[3], 1.0};
        return m;
    };
    const ResidualFn f = [&](const std::vector<double>& p, std::vector<double>& r, std::vector<std::vector<double>>* jac) {
        const PeakModel m = model_of(p);
        r.resize(s.size());
        if (jac) jac->assign(s.size(), std::vector<double>(4, 0.0));
        for (size_t i = 0; i < s.size(); ++i) {
            const double w = std::sqrt(s[i].weight), v = s[i].u * s[i].u;
            if (!(v < vmax)) {
                r[i] = -w * s[i].y;
                continue;
            }
            const double num = m.numerator(v), den = m.denominator(v);
            r[i] = w * (num / den - s[i].y);
            if (jac) {
                (*jac)[i][0] = w * v * v / den;
                (*jac)[i][1] = w * v / den;
                (*jac)[i][2] = -w * num * v * v / (den * den);
                (*jac)[i][3] = -w * num * v / (den * den);
            }
        }
    };
    const AcceptFn ok = [&](const std::vector<double>& p) { return denominator_positive(model_of(p)); };
    const std::vector<double> p0{start.c[0], start.c[1], start.c[3], start.c[4]};
    FitOutcome out;
    if (!ok(p0)) return out;
    const LmResult lm = levenberg_marquardt(f, p0, ok);
    out.model = model_of(lm.p);
    out.cost = weighted_cost(out.model, s);
    out.valid = true;
    return out;
}

FitOutcome fit_with_support_search(const std::vector<Sample>& s, double lo, double hi, int steps) {
    // Scan, warm-starting each fit from the previous one.
    std::vector<double> grid(steps + 1);
    std::vector<FitOutcome> fits(steps + 1);
    size_t best = 0;
    const PeakModel* prev = nullptr;
    for (int i = 0; i <= steps; ++i) {
        grid[i] = lo + (hi - lo) * i / steps;
        fits[i] = fit_fixed_support(s, grid[i], prev);
        if (fits[i].valid) prev = &fits[i].model;
        if (fits[i].valid && (!fits[best].valid || fits[i].cost < fits[best].cost)) best = i;
    }
    if (!fits[best].valid) return fits[best];
    // Golden section on the bracket around the best grid point.
    double a = grid[best > 0 ? best - 1 : 0], b = grid[std::min<size_t>(best + 1, steps)];
    FitOutcome result = fits[best];
    const PeakModel seed = result.model;
    auto eval = [&](double u) {
        FitOutcome o = fit_fixed_support(s, u, &seed);
        if (o.valid && o.cost < result.cost) result = o;
        return o.valid ? o.cost : std::numeric_limits<double>::infinity();
    };
    golden_section(eval, a, b, 1e-9, 1e-9);
    return result;
}

namespace {

// How far a line may move from its start in the fits below, pixels: its window is
// wider, and a line that leaves it would have no pixels left to bring it back.
constexpr double kLineReach = 1.5;

// Gauss-Newton on one line's position p and amplitude a with the shape held: a few
// steps of the 2 x 2 normal equations (a shape held, the problem is nearly linear).
double fit_line(const PeakModel& m, const ImageLine& l, double& p, double& a) {
    double cost = 0;
    for (int it = 0; it < 8; ++it) {
        double saa = 0, sap = 0, spp = 0, ba = 0, bp = 0;
        cost = 0;
        for (size_t k = 0; k < l.y.size(); ++k) {
            const double u = static_cast<double>(l.first + static_cast<int>(k)) - p;
            const double i = m.value(u), di = -a * m.derivative(u);  // d model / d p
            const double r = l.y[k] - a * i;
            cost += r * r;
            saa += i * i;
            sap += i * di;
            spp += di * di;
            ba += i * r;
            bp += di * r;
        }
        const double det = saa * spp - sap * sap;
        if (!(det > 0)) break;
        const double da = (ba * spp - bp * sap) / det, dp = (saa * bp - sap * ba) / det;
        a += da;
        p += dp;
        if (std::abs(p - l.position) > kLineReach) {
            // left its window (a support too narrow for it): back to its start, held
            p = l.position;
            a = l.amplitude;
            break;
        }
        if (std::abs(dp) < 1e-9 && std::abs(da) < 1e-9 * std::abs(a)) break;
    }
    return cost;
}

}  // namespace

// A line's shape as the firmware's NLSQ assumes it: model_ok, its peak at u = 0 (I at
// most 1.02 on the support: the nominal model's flat top overshoots by 1e-3, a spike
// would by far more), a top (I >= 0.9 within 0.15 px: no delta at 0 over a lower
// plateau, which fits pixel samples as well), |c| <= 1e3, and a denominator that stays
// away from 0 (>= 0.05 on the support: no near-pole spike for the fit to exploit).
bool line_shape_ok(const PeakModel& m) {
    if (!model_ok(m)) return false;
    // a top, not a spike: I >= 0.9 within 0.15 px of the centre; and coefficients the
    // firmware's floats evaluate well (K, E from them without cancellation)
    for (const double c : m.c)
        if (!(std::abs(c) <= 1e3)) return false;
    if (m.umax <= 0.15 || m.value(0.15) < 0.9) return false;
    for (int k = 1; k < 256; ++k) {
        const double u = m.umax * k / 256.0;
        if (m.value(u) > 1.02 || m.denominator(u * u) < 0.05) return false;
    }
    return true;
}

namespace {

double image_cost(const PeakModel& m, const std::vector<ImageLine>& lines, const std::vector<double>& pos,
                  const std::vector<double>& amp) {
    double cost = 0;
    for (size_t i = 0; i < lines.size(); ++i)
        for (size_t k = 0; k < lines[i].y.size(); ++k) {
            const double r = lines[i].y[k] - amp[i] * m.value(static_cast<double>(lines[i].first + static_cast<int>(k)) - pos[i]);
            cost += r * r;
        }
    return cost;
}

// The joint least squares at a fixed U_MAX: Levenberg-Marquardt on (c2, c4, c5) and every
// line's (amplitude, position) at once, the normal equations reduced to the three shape
// parameters by the Schur complement of the lines' 2 x 2 blocks (the lines share nothing
// but the shape). Steps that leave the model's domain (model_ok) are shortened.
double joint_fixed_support(const std::vector<ImageLine>& lines, double umax, PeakModel& m, std::vector<double>& pos,
                           std::vector<double>& amp) {
    const double vmax = umax * umax;
    double cost = image_cost(m, lines, pos, amp), lambda = 1e-3;
    const size_t n = lines.size();
    std::vector<std::array<double, 3>> A(n), g(n);  // per line: A = [aa, ap, pp], g = [ga, gp, -]
    std::vector<std::array<double, 6>> B(n);        // per line: 2 x 3, row-major
    for (int it = 0; it < 200; ++it) {
        std::vector<std::vector<double>> C(3, std::vector<double>(3, 0.0));
        std::vector<double> h(3, 0.0);
        for (size_t i = 0; i < n; ++i) {
            A[i] = {0, 0, 0};
            g[i] = {0, 0, 0};
            B[i] = {0, 0, 0, 0, 0, 0};
            const double a = amp[i];
            for (size_t k = 0; k < lines[i].y.size(); ++k) {
                const double u = static_cast<double>(lines[i].first + static_cast<int>(k)) - pos[i], v = u * u;
                double ji = 0, jp = 0, js[3] = {0, 0, 0}, model = 0;
                if (v < vmax) {
                    const double num = m.numerator(v), den = m.denominator(v);
                    ji = num / den;
                    model = a * ji;
                    jp = -a * m.derivative(u);
                    js[0] = a * v * (1 - v / vmax) / den;
                    js[1] = -a * num * v * v / (den * den);
                    js[2] = -a * num * v / (den * den);
                }
                const double r = lines[i].y[k] - model;
                A[i][0] += ji * ji;
                A[i][1] += ji * jp;
                A[i][2] += jp * jp;
                g[i][0] += ji * r;
                g[i][1] += jp * r;
                for (int q = 0; q < 3; ++q) {
                    B[i][q] += ji * js[q];
                    B[i][3 + q] += jp * js[q];
                    h[q] += js[q] * r;
                    for (int t = 0; t < 3; ++t) C[q][t] += js[q] * js[t];
                }
            }
        }
        bool improved = false;
        for (int tries = 0; tries < 12 && !improved; ++tries) {
            // damped blocks, Schur complement
            std::vector<std::vector<double>> S = C;
            std::vector<double> rhs = h;
            for (int q = 0; q < 3; ++q) S[q][q] *= 1 + lambda;
            std::vector<std::array<double, 4>> inv(n);
            bool ok = true;
            for (size_t i = 0; i < n; ++i) {
                const double aa = A[i][0] * (1 + lambda), pp = A[i][2] * (1 + lambda), ap = A[i][1];
                const double det = aa * pp - ap * ap;
                if (!(det > 1e-12 * aa * pp) || !(aa > 0)) {
                    // a line the support leaves (almost) no pixels of: held this step
                    inv[i] = {0, 0, 0, 0};
                    continue;
                }
                inv[i] = {pp / det, -ap / det, -ap / det, aa / det};
                // S -= B^T inv B, rhs -= B^T inv g
                for (int q = 0; q < 3; ++q) {
                    const double x0 = inv[i][0] * B[i][q] + inv[i][1] * B[i][3 + q];
                    const double x1 = inv[i][2] * B[i][q] + inv[i][3] * B[i][3 + q];
                    for (int t = 0; t < 3; ++t) S[q][t] -= x0 * B[i][t] + x1 * B[i][3 + t];
                    rhs[q] -= x0 * g[i][0] + x1 * g[i][1];
                }
            }
            if (!ok || !solve_spd(S, rhs)) {
                lambda *= 10;
                continue;
            }
            PeakModel tm = fixed_model({m.c[1] + rhs[0], m.c[3] + rhs[1], m.c[4] + rhs[2]}, umax);
            std::vector<double> tp = pos, ta = amp;
            for (size_t i = 0; i < n; ++i) {
                const double r0 = g[i][0] - (B[i][0] * rhs[0] + B[i][1] * rhs[1] + B[i][2] * rhs[2]);
                const double r1 = g[i][1] - (B[i][3] * rhs[0] + B[i][4] * rhs[1] + B[i][5] * rhs[2]);
                ta[i] += inv[i][0] * r0 + inv[i][1] * r1;
                tp[i] += inv[i][2] * r0 + inv[i][3] * r1;
            }
            bool inside = true;
            for (size_t i = 0; i < n && inside; ++i) inside = std::abs(tp[i] - lines[i].position) <= kLineReach;
            const double tc = inside && line_shape_ok(tm) ? image_cost(tm, lines, tp, ta) : std::numeric_limits<double>::infinity();
            if (tc < cost) {
                improved = true;
                const double rel = (cost - tc) / cost;
                m = tm;
                pos = tp;
                amp = ta;
                cost = tc;
                lambda = std::max(lambda / 3, 1e-9);
                if (rel < 1e-10) return cost;
            } else {
                lambda *= 4;
            }
        }
        if (!improved) break;
    }
    return cost;
}

}  // namespace

ImageShapeFit fit_shape_from_images(const std::vector<ImageLine>& lines, const PeakModel& start, double umax_lo,
                                    double umax_hi, int max_rounds) {
    ImageShapeFit f;
    f.model = start;
    f.position.resize(lines.size());
    f.amplitude.resize(lines.size());
    size_t pixels = 0;
    for (size_t i = 0; i < lines.size(); ++i) {
        f.position[i] = lines[i].position;
        f.amplitude[i] = lines[i].amplitude;
        pixels += lines[i].y.size();
    }
    if (lines.empty()) return f;
    for (size_t i = 0; i < lines.size(); ++i) fit_line(f.model, lines[i], f.position[i], f.amplitude[i]);
    if (max_rounds > 0) {
        // The joint least squares (all parameters at once) for each U_MAX, and U_MAX by a
        // scan and golden section. Each start: the best shape so far (at first the
        // caller's) stretched to the new support, I(u umax_best / umax) (the root moves
        // with it; the shape stays one the firmware assumes), each line's position and
        // amplitude refitted to it.
        struct Sol {
            PeakModel m;
            std::vector<double> pos, amp;
            double cost = std::numeric_limits<double>::infinity();
        };
        Sol best{f.model, f.position, f.amplitude, std::numeric_limits<double>::infinity()};
        auto stretched = [](const PeakModel& m, double umax) {
            const double s2 = (m.umax / umax) * (m.umax / umax);
            PeakModel o = m;
            o.c[0] = m.c[0] * s2 * s2;
            o.c[1] = m.c[1] * s2;
            o.c[3] = m.c[3] * s2 * s2;
            o.c[4] = m.c[4] * s2;
            o.umax = umax;
            return o;
        };
        // A first candidate from block coordinate descent on the same objective (three
        // rounds: positions and amplitudes with the shape held, then the shape alone by
        // fit_with_support_search on the samples (pixel - position, y / amplitude)
        // weighted by amplitude^2), refined by the joint fit at its U_MAX.
        {
            Sol s{f.model, f.position, f.amplitude, 0};
            bool ok = false;
            for (int r = 0; r < 3; ++r) {
                std::vector<Sample> smp;
                smp.reserve(pixels);
                for (size_t i = 0; i < lines.size(); ++i) {
                    if (!(s.amp[i] > 0)) continue;
                    for (size_t k = 0; k < lines[i].y.size(); ++k)
                        smp.push_back({static_cast<double>(lines[i].first + static_cast<int>(k)) - s.pos[i], lines[i].y[k] / s.amp[i],
                                       s.amp[i] * s.amp[i]});
                }
                const FitOutcome o = fit_with_support_search(smp, umax_lo, umax_hi);
                if (!o.valid || !line_shape_ok(o.model)) break;
                s.m = o.model;
                ok = true;
                for (size_t i = 0; i < lines.size(); ++i) fit_line(s.m, lines[i], s.pos[i], s.amp[i]);
            }
            if (ok) {
                s.cost = joint_fixed_support(lines, s.m.umax, s.m, s.pos, s.amp);
                ++f.rounds;
                best = s;
            }
        }
        // Two starts per U_MAX: the best shape so far stretched to it, and the shape alone
        // fitted at it to the best positions and amplitudes so far (fit_fixed_support).
        auto eval = [&](double umax) {
            double c = std::numeric_limits<double>::infinity();
            for (int k = 0; k < 2; ++k) {
                Sol s{stretched(best.m, umax), best.pos, best.amp, 0};
                if (k == 1) {
                    std::vector<Sample> smp;
                    smp.reserve(pixels);
                    for (size_t i = 0; i < lines.size(); ++i) {
                        if (!(s.amp[i] > 0)) continue;
                        for (size_t j = 0; j < lines[i].y.size(); ++j)
                            smp.push_back({static_cast<double>(lines[i].first + static_cast<int>(j)) - s.pos[i],
                                           lines[i].y[j] / s.amp[i], s.amp[i] * s.amp[i]});
                    }
                    const FitOutcome o = fit_fixed_support(smp, umax, &s.m);
                    if (!o.valid) continue;
                    s.m = o.model;
                }
                if (!line_shape_ok(s.m)) continue;
                for (size_t i = 0; i < lines.size(); ++i) fit_line(s.m, lines[i], s.pos[i], s.amp[i]);
                s.cost = joint_fixed_support(lines, umax, s.m, s.pos, s.amp);
                ++f.rounds;
                c = std::min(c, s.cost);
                if (s.cost < best.cost) best = s;
            }
            return c;
        };
        const int steps = 24;
        std::vector<double> grid(steps + 1), cost(steps + 1);
        size_t bi = 0;
        for (int i = 0; i <= steps; ++i) {
            grid[i] = umax_lo + (umax_hi - umax_lo) * i / steps;
            cost[i] = eval(grid[i]);
            if (cost[i] < cost[bi]) bi = i;
        }
        double a = grid[bi > 0 ? bi - 1 : 0], b = grid[std::min<size_t>(bi + 1, steps)];
        golden_section(eval, a, b, 1e-4, 0);
        f.model = best.m;
        f.position = best.pos;
        f.amplitude = best.amp;
        f.valid = std::isfinite(best.cost) && line_shape_ok(best.m);
    }
    f.cost = image_cost(f.model, lines, f.position, f.amplitude);
    f.rms_counts = std::sqrt(f.cost / static_cast<double>(pixels));
    return f;
}

// ---------------------------------------------------------------- the board's profile

double response_reach_px(const optics::Optics& o) {
    double lo = 0, hi = 1;
    while (o.nominal_response(hi) > 0) hi *= 2;
    for (int i = 0; i < 60; ++i) {
        const double mid = (lo + hi) / 2;
        (o.nominal_response(mid) > 0 ? lo : hi) = mid;
    }
    return hi;
}

std::vector<Sample> nominal_samples(const optics::Optics& o, double span, double step) {
    std::vector<Sample> s;
    const int n = static_cast<int>(std::floor(span / step + 1e-9));
    for (int i = 0; i <= n; ++i) {
        const double u = i * step;
        s.push_back({u, o.nominal_response(u), 1.0});
    }
    for (Sample& x : s) x.weight = 1.0 / s.size();
    return s;
}

std::vector<Sample> field_samples(const optics::Optics& o, const FitConfig& cfg, double span) {
    std::vector<Sample> s;
    const int n_theta = static_cast<int>(std::floor(cfg.field_max_deg / cfg.field_step_deg + 1e-9));
    for (int it = 0; it <= n_theta; ++it) {
        const double theta = it * cfg.field_step_deg;
        const int n_az = it == 0 ? 1 : cfg.field_azimuths;
        for (int ia = 0; ia < n_az; ++ia) {
            const optics::Vec3 s0 = optics::direction_deg(theta, 360.0 * ia / n_az);
            const auto lines = o.lines(s0);
            const double bright = o.fall_off(s0);
            if (!lines || !(bright > 0)) continue;
            for (unsigned line = 0; line < 4; ++line) {
                const double pos = lines->p[line];
                if (pos - span < 0 || pos + span > kDetectorPixels - 1) continue;
                PixelIrradiance out{};
                o.add_line(s0, line, 1.0, out);
                for (int k = static_cast<int>(std::ceil(pos - span)); k <= static_cast<int>(std::floor(pos + span)); ++k)
                    s.push_back({k - pos, out[k] / bright, 1.0});
            }
        }
    }
    for (Sample& x : s) x.weight = 1.0 / s.size();
    return s;
}

ErrorStats errors(const PeakModel& m, const std::vector<Sample>& s) {
    ErrorStats e;
    double wsum = 0, sum = 0;
    for (const Sample& x : s) {
        const double d = m.value(x.u) - x.y;
        sum += x.weight * d * d;
        wsum += x.weight;
        if (std::abs(d) > e.max_abs) {
            e.max_abs = std::abs(d);
            e.at_u = std::abs(x.u);
        }
    }
    e.rms = wsum > 0 ? std::sqrt(sum / wsum) : 0.0;
    e.count = s.size();
    return e;
}

double position_bias_px(const optics::Optics& o, const PeakModel& m, double span, int phases) {
    double worst = 0;
    for (int i = 0; i < phases; ++i) {
        const double pos = static_cast<double>(i) / phases;
        std::vector<double> k, y;
        for (int px = static_cast<int>(std::ceil(pos - span)); px <= static_cast<int>(std::floor(pos + span)); ++px) {
            k.push_back(px);
            y.push_back(o.nominal_response(px - pos));
        }
        // p = (amplitude, position); d(a I(k - x))/dx = -a I'(k - x).
        const ResidualFn f = [&](const std::vector<double>& p, std::vector<double>& r, std::vector<std::vector<double>>* jac) {
            r.resize(k.size());
            if (jac) jac->assign(k.size(), std::vector<double>(2, 0.0));
            for (size_t j = 0; j < k.size(); ++j) {
                const double u = k[j] - p[1], v = m.value(u);
                r[j] = p[0] * v - y[j];
                if (jac) (*jac)[j] = {v, -p[0] * m.derivative(u)};
            }
        };
        const LmResult lm = levenberg_marquardt(f, {1.0, pos});
        worst = std::max(worst, std::abs(lm.p[1] - pos));
    }
    return worst;
}

PeakFit fit_profile(const optics::SensorParams& sensor, const optics::ProfileConfig& profile, const FitConfig& cfg) {
    const optics::Optics o(sensor, profile);
    PeakFit fit;
    fit.profile = o.profile();
    fit.sensor = o.sensor();
    fit.config = cfg;
    fit.fwhm_px = o.fwhm_px();
    fit.reach_px = response_reach_px(o);
    fit.span_px = cfg.span_px > 0 ? cfg.span_px : fit.reach_px + 1.0;

    const std::vector<Sample> nominal = nominal_samples(o, fit.span_px, cfg.step_px);
    const std::vector<Sample> field = field_samples(o, cfg, fit.span_px);
    std::vector<Sample> all = nominal;
    if (cfg.field_weight > 0)
        for (Sample x : field) {
            x.weight *= cfg.field_weight;
            all.push_back(x);
        }
    // U_MAX between just past the half maximum and the end of the sampled span.
    const FitOutcome best = fit_with_support_search(all, 0.6 * fit.fwhm_px, fit.span_px);
    if (!best.valid) throw std::runtime_error("no valid rational peak model fits this profile");
    fit.model = best.model.rounded_to_float();
    fit.nominal = errors(fit.model, nominal);
    fit.field = errors(fit.model, field);
    fit.bias_px = position_bias_px(o, fit.model, fit.span_px);
    fit.field_lines = 0;
    for (size_t i = 0; i < field.size(); ++i)  // a line's samples start at its most negative offset
        if (i == 0 || field[i].u < field[i - 1].u) ++fit.field_lines;
    return fit;
}

// ---------------------------------------------------------------- the header

std::string float_literal(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%#.9g", static_cast<double>(static_cast<float>(v)));
    return std::string(buf) + "f";
}

std::string header_text(const PeakFit& fit, const std::string& command) {
    const PeakModel& m = fit.model;
    const auto d = m.derivative_coeffs();
    const optics::ProfileConfig& pr = fit.profile;
    const optics::SensorParams& se = fit.sensor;
    std::string t;
    t += "/* peak_model_coeffs.h: the SS-411 rational peak model (paper eq. 18).\n";
    t += " *\n";
    t += " * GENERATED by ss411_peak_fit (firmware/fit/); do not edit. Regenerate with\n";
    t += fmt::format(" *   {}\n", command);
    t += " * CI runs `ss411_peak_fit --check firmware/algo/peak_model_coeffs.h` (ctest) to catch\n";
    t += " * a stale copy.\n";
    t += " *\n";
    t += " * Profile fitted: the iss8051 optics model (peripherals/optics.h, docs/OPTICS.md),\n";
    t += fmt::format(" *   slit width {:g} um, sun diameter {:g} deg, limb darkening {}, no diffraction;\n",
                     pr.slit_width * 1e6, pr.sun_diameter_deg, pr.limb_darkening ? "on" : "off");
    t += fmt::format(" *   pitch {:g} um, square aperture {:g} um, psi {:g} deg, h {:g} mm, n {:g}.\n", se.pitch * 1e6,
                     se.aperture * 1e6, se.psi / optics::kDegToRad, se.h * 1e3, se.n_glass);
    t += fmt::format(" *   Nominal line: FWHM {:.3f} px; the pixel response is exactly 0 beyond {:.3f} px.\n", fit.fwhm_px,
                     fit.reach_px);
    t += " *\n";
    t += " * Model (u = offset of the pixel centre from the line, pixels; v = u*u):\n";
    t += " *   |u| <  PEAK_UMAX:  I(u)  = ((C1 v + C2) v + C3) / ((C4 v + C5) v + C6)\n";
    t += " *                      dI/du = u ((D2 v + D1) v + D0) / ((C4 v + C5) v + C6)^2\n";
    t += " *   |u| >= PEAK_UMAX:  I(u) = dI/du = 0   (test v >= PEAK_UMAX2 before evaluating)\n";
    t += " * with D0 = 2 (C2 C6 - C3 C5), D1 = 4 (C1 C6 - C3 C4), D2 = 2 (C1 C5 - C2 C4).\n";
    t += " * C3 = C6 = 1: I(0) = 1, the firmware's amplitude parameter scales it. The numerator's\n";
    t += " * root is at PEAK_UMAX (I is continuous there); the denominator is positive for all u;\n";
    t += " * I > 0 inside the support. Beyond PEAK_UMAX the raw ratio goes negative: the cut is\n";
    t += " * part of the model. For a line at tau0 (u = tau - tau0), dI/dtau0 = -dI/du.\n";
    t += " *\n";
    t += " * Fit: Levenberg-Marquardt on C2, C4, C5 (C1 follows from the root), PEAK_UMAX by\n";
    t += fmt::format(" * golden-section search; samples |u| <= {:.3f} px", fit.span_px);
    t += fit.config.field_weight > 0 ? fmt::format(", field weight {:g}.\n", fit.config.field_weight) : ".\n";
    t += " * Errors of these float constants, peak = 1:\n";
    t += fmt::format(" *   normal incidence ({} offsets, step 1/{:g} px): rms {:.2e}, max {:.2e} at |u| = {:.3f} px\n",
                     fit.nominal.count, 1.0 / fit.config.step_px, fit.nominal.rms, fit.nominal.max_abs, fit.nominal.at_u);
    t += fmt::format(" *   field (lines A-D, {} lines at 0-{:g} deg, add_line / fall_off, {} pixels):\n", fit.field_lines,
                     fit.config.field_max_deg, fit.field.count);
    t += fmt::format(" *                                   rms {:.2e}, max {:.2e} at |u| = {:.3f} px\n", fit.field.rms,
                     fit.field.max_abs, fit.field.at_u);
    t += fmt::format(" *   position bias (amplitude + position fits to the nominal line, 50 sub-pixel\n"
                     " *   phases): at most {:.2e} px\n", fit.bias_px);
    t += " */\n";
    t += "#ifndef PEAK_MODEL_COEFFS_H\n";
    t += "#define PEAK_MODEL_COEFFS_H\n\n";
    const char* names[6] = {"PEAK_C1", "PEAK_C2", "PEAK_C3", "PEAK_C4", "PEAK_C5", "PEAK_C6"};
    for (int i = 0; i < 6; ++i) t += fmt::format("#define {:<11}({})\n", names[i], float_literal(m.c[i]));
    t += "\n";
    t += fmt::format("#define {:<11}({})\n", "PEAK_D0", float_literal(d[0]));
    t += fmt::format("#define {:<11}({})\n", "PEAK_D1", float_literal(d[1]));
    t += fmt::format("#define {:<11}({})\n", "PEAK_D2", float_literal(d[2]));
    t += "\n";
    t += fmt::format("#define {:<11}({})\n", "PEAK_UMAX", float_literal(m.umax));
    t += fmt::format("#define {:<11}({})\n", "PEAK_UMAX2", float_literal(m.umax * m.umax));
    t += "\n#endif /* PEAK_MODEL_COEFFS_H */\n";
    return t;
}

}  // namespace iss::peakfit
