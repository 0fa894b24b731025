// The off-line reference: the firmware's algorithms on the host, in double or float,
// applied to 12-bit ADC images (firmware/algo/ss411.h).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "optics.h"

namespace ss411 {

enum class Precision { Double, Float };

// The configuration of ss_params_t, in double (the firmware's defaults: ss_default_params).
struct Params {
    unsigned peak_pct = 25, dip_pct = 33, max_iter = 10;
    double tol_px = 1e-4, spacing_tol_px = 5.0;
    iss::optics::SensorParams sensor;  // h, rho, psi, phi, n, pitch, D_x, D_y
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

Result process(const AdcImage& image, const Params& p, Precision precision);
const char* fault_name(unsigned fault);

}  // namespace ss411

namespace ss411 {

// Errors against truth over a field of view: the plain mean and the solid-angle
// weighted mean (frames binned in rings of off-axis angle, each ring's mean error
// weighted by the ring's solid angle, so the sampling density in angle does not bias
// it; rings without frames are left out and the weights renormalised).
struct ErrorStats {
    size_t count = 0;
    double mean_deg = 0, weighted_mean_deg = 0, rms_deg = 0, median_deg = 0, p95_deg = 0, max_deg = 0;
};
struct ErrorSample {
    iss::optics::Vec3 truth;
    double error_deg;
};
ErrorStats error_stats(const std::vector<ErrorSample>& samples, double ring_deg = 5.0);

}  // namespace ss411
