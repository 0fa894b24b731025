// The off-line reference: the firmware's algorithms on the host, in double or float,
// applied to 12-bit ADC images (firmware/algo/ss411.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ss411/error_stats.h"
#include "ss411/optics.h"

namespace ss411 {

enum class Precision { Double, Float };

// The unit's peak model (eq. 18, ss_peak_t's coefficients; the derived K, E, F, U_MAX^2
// follow from them): the defaults are the generated constants of algo/peak_model_coeffs.h.
struct PeakModel {
    double c1, c2, c4, c5, umax;
    static PeakModel nominal();
    bool operator==(const PeakModel&) const = default;
};

// The configuration of ss_params_t, in double (the firmware's defaults: ss_default_params).
struct Params {
    unsigned peak_pct = 25, dip_pct = 33, max_iter = 10;
    double tol_px = 1e-4, spacing_tol_px = 5.0;
    bool paper_assignment = false;  // ss_assign alone (the paper's cases; no stray-light rule)
    unsigned sun_q8 = 5674;         // the sun's line: counts per us at normal incidence x 256 (SS_SUN_Q8_DEFAULT)
    iss::optics::SensorParams sensor;  // h, rho, psi, phi, n, pitch, D_x, D_y
    PeakModel peak = PeakModel::nominal();
};

struct Result {
    unsigned fault = 0;     // ss_fault (0 = a fix)
    int type = 255;         // Table 2 type, 255 = none
    unsigned iterations = 0, peaks = 0;
    unsigned bg = 0, peak = 0;
    double m_x = 0, m_y = 0, rms = 0;
    iss::optics::Vec3 s0{};
    bool valid() const { return fault == 0; }
};

using AdcImage = std::array<uint16_t, 256>;

// exposure_us: the image's integration time (the stray-light rule's absolute brightness;
// with 0 no set of more than four peaks is the sun's).
Result process(const AdcImage& image, const Params& p, Precision precision, unsigned exposure_us = 0);
const char* fault_name(unsigned fault);

}  // namespace ss411

namespace ss411 {
using iss::optics::error_stats;
using iss::optics::ErrorSample;
using iss::optics::ErrorStats;
}  // namespace ss411
