#include "reference.h"

#include <math.h>

#include <algorithm>
#include <stdint.h>

#include "peak_model_coeffs.h"

namespace ss_double {
#define SS_REAL_DOUBLE
#include "ss411.h"
#undef SS_REAL_DOUBLE
}  // namespace ss_double
#undef SS411_H
namespace ss_float {
#include "ss411.h"
}

namespace ss411 {

namespace {

template <typename P>
void fill(P& q, const Params& p) {
    using T = decltype(q.h);
    q.peak_pct = static_cast<uint8_t>(p.peak_pct);
    q.dip_pct = static_cast<uint8_t>(p.dip_pct);
    q.max_iter = static_cast<uint8_t>(p.max_iter);
    q.reserved = p.paper_assignment ? 1 : 0;  // SS_OPT_PAPER
    q.tol_px = static_cast<T>(p.tol_px);
    q.spacing_tol_px = static_cast<T>(p.spacing_tol_px);
    q.h = static_cast<T>(p.sensor.h);
    q.rho_x = static_cast<T>(p.sensor.rho_x);
    q.rho_y = static_cast<T>(p.sensor.rho_y);
    q.psi = static_cast<T>(p.sensor.psi);
    q.phi = static_cast<T>(p.sensor.phi);
    q.n_glass = static_cast<T>(p.sensor.n_glass);
    q.pitch = static_cast<T>(p.sensor.pitch);
    q.d_x = static_cast<T>(p.sensor.d_x);
    q.d_y = static_cast<T>(p.sensor.d_y);
    q.seam_px = static_cast<T>(p.sensor.seam_shift_px);
    q.peak.c1 = static_cast<T>(p.peak.c1);
    q.peak.c2 = static_cast<T>(p.peak.c2);
    q.peak.c4 = static_cast<T>(p.peak.c4);
    q.peak.c5 = static_cast<T>(p.peak.c5);
    q.peak.umax = static_cast<T>(p.peak.umax);
}

template <typename R>
Result convert(const R& r) {
    Result o;
    o.fault = r.fault;
    o.type = r.type;
    o.iterations = r.iterations;
    o.peaks = r.peaks;
    o.bg = r.bg;
    o.peak = r.peak;
    o.m_x = r.m_x;
    o.m_y = r.m_y;
    o.rms = r.rms;
    o.s0 = {r.s0[0], r.s0[1], r.s0[2]};
    return o;
}

}  // namespace

PeakModel PeakModel::nominal() { return {PEAK_C1, PEAK_C2, PEAK_C4, PEAK_C5, PEAK_UMAX}; }

Result process(const AdcImage& image, const Params& p, Precision precision, unsigned exposure_us) {
    const auto sun = static_cast<uint16_t>(p.sun_q8);
    const auto t = static_cast<uint16_t>(std::min(exposure_us, 65535u));
    if (precision == Precision::Double) {
        ss_double::ss_params_t q;
        ss_double::ss_derived_t d;
        ss_double::ss_result_t r;
        fill(q, p);
        ss_double::ss_peak_derive(&q.peak);
        ss_double::ss_derive(&q, &d);
        ss_double::ss_process(image.data(), &q, &d, sun, t, &r);
        return convert(r);
    }
    ss_float::ss_params_t q;
    ss_float::ss_derived_t d;
    ss_float::ss_result_t r;
    fill(q, p);
    ss_float::ss_peak_derive(&q.peak);
    ss_float::ss_derive(&q, &d);
    ss_float::ss_process(image.data(), &q, &d, sun, t, &r);
    return convert(r);
}

const char* fault_name(unsigned fault) {
    switch (fault) {
    case 0: return "ok";
    case 1: return "dark";
    case 2: return "saturated";
    case 3: return "few_peaks";
    case 4: return "many_peaks";
    case 5: return "spacing";
    case 6: return "singular";
    case 7: return "diverged";
    case 8: return "field";
    case 9: return "check";
    case 10: return "ambiguous";
    default: return "unknown";
    }
}

}  // namespace ss411

