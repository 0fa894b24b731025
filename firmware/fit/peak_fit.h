// Off-line fit of the paper's rational peak model (eq. 18) to the simulated SS-411 line:
//   I(u) = (c1 u^4 + c2 u^2 + c3) / (c4 u^4 + c5 u^2 + c6),   u in pixels,
// the offset of a pixel centre from the line. c3 = c6 = 1 (I(0) = 1; the firmware's
// amplitude parameter scales it). The model has a support: for |u| >= umax it and its
// derivative are exactly 0 ("drops to zero outside a narrow range"). The fit puts the
// numerator's root at umax, so I is continuous there, and searches umax itself.
// With v = u^2, N(v) = c1 v^2 + c2 v + c3 and D(v) = c4 v^2 + c5 v + c6:
//   dI/du = u (d0 + d1 v + d2 v^2) / D(v)^2,
//   d0 = 2 (c2 c6 - c3 c5), d1 = 4 (c1 c6 - c3 c4), d2 = 2 (c1 c5 - c2 c4)
// (the v^3 terms of N'D - N D' cancel).
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include "ss411/optics.h"

namespace iss::peakfit {

// c[0..5] = c1..c6 of eq. 18, and the support half-width, pixels.
struct PeakModel {
    std::array<double, 6> c{0, 0, 1, 0, 0, 1};
    double umax = 0;

    double numerator(double v) const { return (c[0] * v + c[1]) * v + c[2]; }
    double denominator(double v) const { return (c[3] * v + c[4]) * v + c[5]; }
    // I(u): N / D inside the support, exactly 0 outside.
    double value(double u) const;
    // dI/du from the d0..d2 form (exactly 0 outside the support).
    double derivative(double u) const;
    // d0, d1, d2 of the derivative numerator (header comment).
    std::array<double, 3> derivative_coeffs() const;
    // The same model with every constant rounded to float (what the firmware gets).
    PeakModel rounded_to_float() const;
};

// D(v) > 0 for every v >= 0 (no real root in u).
bool denominator_positive(const PeakModel& m);
// N(v) > 0 on [0, umax^2) (so I > 0 inside the support, given D > 0).
bool numerator_positive_inside(const PeakModel& m);

// A weighted observation of the peak shape: the response y at offset u.
struct Sample {
    double u = 0;
    double y = 0;
    double weight = 1;
};

// ---------------------------------------------------------------- Levenberg-Marquardt

// Residuals r (size m) and, when jac is non-null, the Jacobian (m rows of n) at p.
using ResidualFn = std::function<void(const std::vector<double>& p, std::vector<double>& r,
                                      std::vector<std::vector<double>>* jac)>;
// Rejects a trial point (e.g. outside the model's domain); the step is then shortened.
using AcceptFn = std::function<bool(const std::vector<double>& p)>;

struct LmOptions {
    int max_iterations = 500;
    double lambda0 = 1e-3;
    double tolerance = 1e-15;  // relative decrease of the cost, and relative step, to stop
};
struct LmResult {
    std::vector<double> p;
    double cost = 0;  // sum of squared residuals / 2
    int iterations = 0;
    bool converged = false;
};
// Minimises |r(p)|^2 / 2 from p0 (Marquardt's scaled damping; the normal equations are
// solved by Cholesky). p0 must be accepted.
LmResult levenberg_marquardt(const ResidualFn& f, std::vector<double> p0, const AcceptFn& accept = nullptr,
                             const LmOptions& opt = {});

// Solves the symmetric positive definite system a x = b (Cholesky); false if not SPD.
bool solve_spd(std::vector<std::vector<double>> a, std::vector<double>& b);

// ---------------------------------------------------------------- the model fit

// Fits c1, c2, c4, c5 (c3 = c6 = 1) with the numerator's root held at umax: c1 =
// -(1 + c2 umax^2) / umax^4, so the free parameters are c2, c4, c5. Samples at
// |u| >= umax are compared with 0. Starts from `start` if it has the same umax and
// is valid, else from a flat-topped guess through the samples' half maximum.
struct FitOutcome {
    PeakModel model;
    double cost = 0;  // sum of weight * error^2
    bool valid = false;
};
FitOutcome fit_fixed_support(const std::vector<Sample>& s, double umax, const PeakModel* start = nullptr);

// Unconstrained: all four of c1, c2, c4, c5 free, umax only marks where the samples are
// cut (for data from a model without a root, e.g. tests).
FitOutcome fit_free(const std::vector<Sample>& s, double umax, const PeakModel& start);

// Searches umax in [lo, hi] (a scan of `steps` points, then golden section) for the
// smallest cost of fit_fixed_support.
FitOutcome fit_with_support_search(const std::vector<Sample>& s, double lo, double hi, int steps = 40);

// ---------------------------------------------------------------- the board's profile

struct FitConfig {
    double span_px = 0;         // sample |u| <= span (0: the response's reach + 1 px)
    double step_px = 1.0 / 64;  // nominal sampling step
    double field_weight = 0;    // weight of the field samples against the nominal ones
    double field_max_deg = 70;  // field directions: off-axis angles 0, 10, ..., max
    double field_step_deg = 10;
    int field_azimuths = 8;     // equally spaced azimuths per off-axis angle
};

// Where the nominal response ends: the smallest offset beyond which it is 0 (pixels).
double response_reach_px(const optics::Optics& o);
// The normal-incidence response at 0, step, 2 step, ... <= span (the model is even, so
// one side suffices). Weights sum to 1.
std::vector<Sample> nominal_samples(const optics::Optics& o, double span, double step);
// Single lines (A-D) rendered with add_line over the field, normalised by their
// brightness (Optics::fall_off), at offsets k - position of each pixel within span.
// Weights sum to 1.
std::vector<Sample> field_samples(const optics::Optics& o, const FitConfig& cfg, double span);

struct ErrorStats {
    double rms = 0;      // weighted rms of model - response (peak = 1)
    double max_abs = 0;
    double at_u = 0;     // where the largest error is
    size_t count = 0;
};
ErrorStats errors(const PeakModel& m, const std::vector<Sample>& s);

// Pixel-locking of the model on the nominal line: least-squares fits of amplitude and
// position to the line sampled at pixel centres, for `phases` sub-pixel positions in
// [0, 1); the largest |fitted - true| position, pixels.
double position_bias_px(const optics::Optics& o, const PeakModel& m, double span, int phases = 50);

struct PeakFit {
    optics::ProfileConfig profile;
    optics::SensorParams sensor;
    FitConfig config;
    double fwhm_px = 0;
    double reach_px = 0;
    double span_px = 0;
    PeakModel model;          // rounded to float: the header's constants
    ErrorStats nominal;       // of the float constants
    ErrorStats field;
    size_t field_lines = 0;
    double bias_px = 0;       // position_bias_px of the float constants
};
// The whole fit for one profile configuration; throws std::runtime_error if no valid
// model (positive denominator and numerator inside the support) was found.
PeakFit fit_profile(const optics::SensorParams& sensor, const optics::ProfileConfig& profile, const FitConfig& cfg = {});

// ---------------------------------------------------------------- from a unit's images

// One line in an ADC image, for the self-calibrated shape fit: the background-subtracted
// pixel values of a window around it (pixels first .. first + y.size() - 1) and a start
// for its position (pixels) and amplitude (counts).
struct ImageLine {
    int first = 0;
    std::vector<double> y;
    double position = 0, amplitude = 0;
};
struct ImageShapeFit {
    PeakModel model;          // double precision
    std::vector<double> position, amplitude;  // per line, at the solution
    double rms_counts = 0;    // of the pixel residuals
    double cost = 0;          // sum of squared residuals, counts^2
    int rounds = 0;           // U_MAX values tried
    bool valid = false;
};
// The shape shared by all lines, fitted jointly with each line's own position and
// amplitude (no truth, no geometry: a self-calibration): least squares over every
// window pixel of y - amplitude * I(pixel - position): the joint Levenberg-Marquardt on
// c2, c4, c5 (c1 from the root at U_MAX) and all lines' amplitudes and positions at once
// (the Schur complement of the lines' 2 x 2 blocks), for each U_MAX of a scan (25
// points) and golden section over [umax_lo, umax_hi], each started from the best shape
// so far stretched to that support; steps must keep line_shape_ok. max_rounds 0: the
// start model held (only positions and amplitudes fitted: its residual); rounds counts
// the U_MAX tried.
ImageShapeFit fit_shape_from_images(const std::vector<ImageLine>& lines, const PeakModel& start, double umax_lo,
                                    double umax_hi, int max_rounds = 3);

// model_ok, I <= 1.02 on the support (the peak at u = 0), I >= 0.9 within 0.15 px (a top,
// not a spike), |c| <= 1e3, the denominator >= 0.05 on the support: the shape the
// firmware's NLSQ assumes (fit_shape_from_images keeps to it).
bool line_shape_ok(const PeakModel& m);

// A float literal with 9 significant digits ("1.00000000f", "-4.53015372e-03f").
std::string float_literal(double v);
// The C header `firmware/algo/peak_model_coeffs.h`; `command` is the regenerate command.
std::string header_text(const PeakFit& fit, const std::string& command);

}  // namespace iss::peakfit
