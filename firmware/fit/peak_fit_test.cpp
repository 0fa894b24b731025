// The eq. 18 peak-model fit: the solver, the model's properties, the fit of the board's
// profile and the generated header.
#include "peak_fit.h"

#include <cmath>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

extern "C" {
// peak_model_eval.c: the firmware-side C99 float evaluation of the committed header.
float peak_model_value(float u);
float peak_model_slope(float u);
}

namespace iss::peakfit {
namespace {

// The default profile's fit, computed once (about 40 ms).
const PeakFit& default_fit() {
    static const PeakFit fit = fit_profile(optics::SensorParams{}, optics::ProfileConfig{});
    return fit;
}

// A model with c3 = c6 = 1 and the numerator's root at umax.
PeakModel rooted(double c2, double c4, double c5, double umax) {
    PeakModel m;
    const double v = umax * umax;
    m.c = {-(1 + c2 * v) / (v * v), c2, 1.0, c4, c5, 1.0};
    m.umax = umax;
    return m;
}

std::vector<Sample> sample_model(const PeakModel& m, double span, double step) {
    std::vector<Sample> s;
    for (double u = 0; u <= span + 1e-12; u += step) s.push_back({u, m.value(u), 1.0});
    for (Sample& x : s) x.weight = 1.0 / s.size();
    return s;
}

// ---------------------------------------------------------------- the solver

TEST(PeakFitSolver, CholeskySolvesAndRejectsIndefinite) {
    std::vector<double> b{1, 2, 3};
    ASSERT_TRUE(solve_spd({{4, 2, 0}, {2, 5, 1}, {0, 1, 3}}, b));
    // Check A x = (1, 2, 3).
    EXPECT_NEAR(4 * b[0] + 2 * b[1], 1, 1e-12);
    EXPECT_NEAR(2 * b[0] + 5 * b[1] + b[2], 2, 1e-12);
    EXPECT_NEAR(b[1] + 3 * b[2], 3, 1e-12);
    std::vector<double> c{1, 1};
    EXPECT_FALSE(solve_spd({{1, 2}, {2, 1}}, c));
}

TEST(PeakFitSolver, LevenbergMarquardtSolvesRosenbrock) {
    // r = (10 (y - x^2), 1 - x): minimum 0 at (1, 1), along a curved valley.
    const ResidualFn f = [](const std::vector<double>& p, std::vector<double>& r, std::vector<std::vector<double>>* j) {
        r = {10 * (p[1] - p[0] * p[0]), 1 - p[0]};
        if (j) *j = {{-20 * p[0], 10}, {-1, 0}};
    };
    const LmResult res = levenberg_marquardt(f, {-1.2, 1.0});
    EXPECT_TRUE(res.converged);
    EXPECT_NEAR(res.p[0], 1, 1e-8);
    EXPECT_NEAR(res.p[1], 1, 1e-8);
}

TEST(PeakFitSolver, RejectedRegionIsNeverEntered) {
    // Minimise (x - 2)^2 with x <= 1 enforced by the acceptance test: stops at the boundary side.
    const ResidualFn f = [](const std::vector<double>& p, std::vector<double>& r, std::vector<std::vector<double>>* j) {
        r = {p[0] - 2};
        if (j) *j = {{1}};
    };
    const LmResult res = levenberg_marquardt(f, {0.0}, [](const std::vector<double>& p) { return p[0] <= 1; });
    EXPECT_LE(res.p[0], 1.0);
    EXPECT_GT(res.p[0], 0.99);
}

// ---------------------------------------------------------------- the model

TEST(PeakModel, DenominatorPositivityTest) {
    PeakModel m;
    m.umax = 1;
    m.c = {0, 0, 1, 1, -1.9, 1};  // 1 - 1.9 v + v^2: discriminant < 0
    EXPECT_TRUE(denominator_positive(m));
    m.c[4] = -2.1;  // real positive roots
    EXPECT_FALSE(denominator_positive(m));
    m.c = {0, 0, 1, -0.01, 1, 1};  // negative leading term: a root at large v
    EXPECT_FALSE(denominator_positive(m));
    m.c = {0, 0, 1, 0, 0.5, 1};
    EXPECT_TRUE(denominator_positive(m));
}

TEST(PeakModel, NumeratorRootInsideTheSupportIsCaught) {
    PeakModel m = rooted(-0.2, 0.1, -0.2, 2.0);
    EXPECT_TRUE(numerator_positive_inside(m));
    m.umax = 2.1;  // the root is now inside
    EXPECT_FALSE(numerator_positive_inside(m));
    m.umax = 1.9;
    EXPECT_TRUE(numerator_positive_inside(m));
}

// ---------------------------------------------------------------- the board's profile

// The bound: the model should be no worse than the noise of one pixel on a bright line.
// The detector's 2.9 V swing holds 290,000 electrons, so shot noise at a near-saturated
// peak is 5.4 mV rms = 1.9e-3 of the peak (detector.h); the fit reaches 1.73e-3 rms on
// the nominal line and 2.31e-3 over the 70 deg field (where the sun's blur is narrower).
TEST(PeakFitProfile, NominalRmsBelowShotNoiseOfABrightPixel) {
    const PeakFit& f = default_fit();
    EXPECT_LT(f.nominal.rms, 2.0e-3);
    EXPECT_LT(f.nominal.max_abs, 1.0e-2);
    EXPECT_GT(f.nominal.count, 200u);
}

TEST(PeakFitProfile, FieldLinesFitAsWell) {
    const PeakFit& f = default_fit();
    EXPECT_EQ(f.field_lines, 4u * (1 + 7 * 8));  // 0, 10, ..., 70 deg x 8 azimuths x 4 lines
    EXPECT_LT(f.field.rms, 3.0e-3);
    EXPECT_LT(f.field.max_abs, 1.5e-2);
}

// 1 px of mean pair position is about 1 deg at the boresight (44.9 um across the array
// against h / n = 2.65 mm per radian), so 5e-3 px of pixel-locking is 0.005 deg.
TEST(PeakFitProfile, PositionBiasIsSmall) { EXPECT_LT(default_fit().bias_px, 5e-3); }

TEST(PeakFitProfile, PeakIsOneAndFlat) {
    const PeakModel& m = default_fit().model;
    EXPECT_EQ(m.c[2], 1.0);
    EXPECT_EQ(m.c[5], 1.0);
    EXPECT_EQ(m.value(0), 1.0);
    EXPECT_EQ(m.derivative(0), 0.0);
}

TEST(PeakFitProfile, DenominatorPositiveEverywhere) {
    const PeakModel& m = default_fit().model;
    EXPECT_TRUE(denominator_positive(m));
    for (double v = 0; v < 1e4; v = v * 1.05 + 1e-3) EXPECT_GT(m.denominator(v), 0) << "v = " << v;
}

TEST(PeakFitProfile, SupportCutsToZeroContinuously) {
    const PeakModel& m = default_fit().model;
    const double reach = default_fit().reach_px;
    EXPECT_GT(m.umax, default_fit().fwhm_px / 2);
    EXPECT_LE(m.umax, reach);
    // Positive inside, continuous at the cut, exactly 0 (value and slope) outside.
    EXPECT_TRUE(numerator_positive_inside(m));
    for (double u = 0; u < m.umax; u += 1.0 / 256) EXPECT_GT(m.value(u), 0) << "u = " << u;
    EXPECT_LT(std::abs(m.value(m.umax * (1 - 1e-9))), 1e-5);
    EXPECT_LT(std::abs(m.value(std::nextafter(m.umax, 0.0))), 1e-5);
    for (double u : {m.umax, -m.umax, m.umax * 1.001, 3.0, 10.0, 1e3}) {
        EXPECT_EQ(m.value(u), 0.0) << "u = " << u;
        EXPECT_EQ(m.derivative(u), 0.0) << "u = " << u;
    }
    // Beyond the cut the true response is the small tail the model gives up.
    optics::Optics o;
    EXPECT_LT(o.nominal_response(m.umax), 1e-2);
}

TEST(PeakFitProfile, AnalyticDerivativeMatchesFiniteDifference) {
    const PeakModel& m = default_fit().model;
    const double h = 1e-5;
    for (double u = -m.umax + 2 * h; u < m.umax - 2 * h; u += 0.01) {
        const double fd = (m.value(u + h) - m.value(u - h)) / (2 * h);
        EXPECT_NEAR(m.derivative(u), fd, 1e-7) << "u = " << u;
    }
    // Odd in u, and the peak falls on both sides.
    EXPECT_EQ(m.derivative(-1.0), -m.derivative(1.0));
    EXPECT_LT(m.derivative(1.0), 0.0);
}

// ---------------------------------------------------------------- recovery of known models

TEST(PeakFitSynthetic, RecoversRootedModelAtKnownSupport) {
    const PeakModel truth = rooted(-0.25, 0.12, -0.28, 2.4);
    ASSERT_TRUE(denominator_positive(truth));
    const auto s = sample_model(truth, 3.5, 1.0 / 64);
    const FitOutcome f = fit_fixed_support(s, 2.4);
    ASSERT_TRUE(f.valid);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(f.model.c[i], truth.c[i], 1e-8) << "c" << i + 1;
    EXPECT_LT(f.cost, 1e-20);
}

TEST(PeakFitSynthetic, SupportSearchRecoversUmax) {
    const PeakModel truth = rooted(-0.1, 0.3, 0.1, 1.8);
    const auto s = sample_model(truth, 3.0, 1.0 / 64);
    const FitOutcome f = fit_with_support_search(s, 1.0, 3.0);
    ASSERT_TRUE(f.valid);
    EXPECT_NEAR(f.model.umax, 1.8, 1e-6);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(f.model.c[i], truth.c[i], 1e-5) << "c" << i + 1;
}

TEST(PeakFitSynthetic, FreeFitRecoversModelWithoutRoot) {
    // A Lorentzian-like peak with a numerator that never vanishes.
    PeakModel truth;
    truth.c = {0.02, 0.3, 1.0, 0.4, 0.8, 1.0};
    truth.umax = 4.0;
    const auto s = sample_model(truth, 4.0 - 1e-9, 1.0 / 32);
    PeakModel start = truth;
    start.c = {0.0, 0.1, 1.0, 0.2, 0.5, 1.0};
    const FitOutcome f = fit_free(s, truth.umax, start);
    ASSERT_TRUE(f.valid);
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(f.model.c[i], truth.c[i], 1e-7) << "c" << i + 1;
}

// ---------------------------------------------------------------- the header

TEST(PeakFitHeader, FloatLiteralsHaveNineSignificantDigits) {
    EXPECT_EQ(float_literal(1.0), "1.00000000f");
    EXPECT_EQ(float_literal(-0.25), "-0.250000000f");
    EXPECT_EQ(float_literal(0x1p-10), "0.000976562500f");
    EXPECT_EQ(float_literal(0x1p-20), "9.53674316e-07f");
    // Round trip of a float through its literal.
    const float x = 0.123456789f;
    EXPECT_EQ(std::strtof(float_literal(x).c_str(), nullptr), x);
}

TEST(PeakFitHeader, TextIsCompleteAndDeterministic) {
    const std::string t = header_text(default_fit(), "CMD");
    const PeakFit again = fit_profile(optics::SensorParams{}, optics::ProfileConfig{});
    EXPECT_EQ(t, header_text(again, "CMD"));
    for (const char* key : {"#ifndef PEAK_MODEL_COEFFS_H", "#define PEAK_MODEL_COEFFS_H", "GENERATED", "CMD",
                            "slit width 135 um", "sun diameter 0.5329 deg", "limb darkening off", "#define PEAK_C1",
                            "#define PEAK_C6", "#define PEAK_D0", "#define PEAK_UMAX ", "#define PEAK_UMAX2", "#endif"})
        EXPECT_NE(t.find(key), std::string::npos) << key;
    // The constants in the text are the model's floats (9 digits round-trip a float).
    const auto at = t.find("#define PEAK_C2");
    const float c2 = std::strtof(t.c_str() + t.find('(', at) + 1, nullptr);
    EXPECT_EQ(c2, static_cast<float>(default_fit().model.c[1]));
}

TEST(PeakFitHeader, ProfileOptionsChangeTheFit) {
    optics::ProfileConfig p;
    p.limb_darkening = true;
    const PeakFit f = fit_profile(optics::SensorParams{}, p);
    EXPECT_NE(f.model.c, default_fit().model.c);
    EXPECT_NE(header_text(f, "x").find("limb darkening on"), std::string::npos);
    EXPECT_LT(f.nominal.rms, 2.0e-3);
}

// The committed header, evaluated in float by C99 code as the firmware will, agrees with
// the model fitted now (a stale header is caught exactly by the --check ctest as well).
TEST(PeakFitHeader, CommittedHeaderEvaluatesLikeTheModelInFloat) {
    const PeakModel& m = default_fit().model;
    for (double u = -3; u <= 3; u += 1.0 / 128) {
        EXPECT_NEAR(peak_model_value(static_cast<float>(u)), m.value(static_cast<float>(u)), 2e-6) << "u = " << u;
        EXPECT_NEAR(peak_model_slope(static_cast<float>(u)), m.derivative(static_cast<float>(u)), 1e-5) << "u = " << u;
    }
}

}  // namespace
}  // namespace iss::peakfit

namespace iss::peakfit {
namespace {

// Lines drawn from `truth` at random sub-pixel positions and amplitudes, no noise; the
// starts up to 0.3 px off, the amplitude start the middle pixel.
struct Drawn {
    std::vector<ImageLine> lines;
    std::vector<double> pos, amp;
};
Drawn draw_lines(const PeakModel& truth, int n) {
    Drawn d;
    uint32_t seed = 12345;
    auto uniform = [&seed] {
        seed = seed * 1664525u + 1013904223u;
        return (seed >> 8) / 16777216.0;
    };
    for (int i = 0; i < n; ++i) {
        const double p = 20 + 2 * i + uniform(), a = 1500 + 1000 * uniform();
        ImageLine l;
        l.first = static_cast<int>(std::lround(p)) - 4;
        for (int k = 0; k < 9; ++k) l.y.push_back(a * truth.value(l.first + k - p));
        l.position = p + 0.6 * (uniform() - 0.5);
        l.amplitude = l.y[4];
        d.lines.push_back(l);
        d.pos.push_back(p);
        d.amp.push_back(a);
    }
    return d;
}
double worst_position_error(const ImageShapeFit& f, const Drawn& d) {
    double w = 0;
    for (size_t i = 0; i < d.pos.size(); ++i) w = std::max(w, std::abs(f.position[i] - d.pos[i]));
    return w;
}

// The self-calibrated shape fit (fit_shape_from_images) on a unit whose 3 px lines are
// 8 % wider than the nominal model (the default model stretched), from the nominal
// model: the shape, every position and amplitude come back; the start model, held, fits
// far worse.
TEST(ShapeFromImages, RecoversTheLineShapeWithoutTruth) {
    const PeakModel start = default_fit().model;
    PeakModel truth = start;
    const double s2 = 1 / (1.08 * 1.08);
    truth.c = {start.c[0] * s2 * s2, start.c[1] * s2, 1.0, start.c[3] * s2 * s2, start.c[4] * s2, 1.0};
    truth.umax = start.umax * 1.08;
    const Drawn d = draw_lines(truth, 120);
    const ImageShapeFit held = fit_shape_from_images(d.lines, start, start.umax, start.umax, 0);
    const ImageShapeFit f = fit_shape_from_images(d.lines, start, 0.6, 3.95);
    ASSERT_TRUE(f.valid);
    EXPECT_GT(held.rms_counts, 20.0);
    EXPECT_LT(f.rms_counts, 0.5) << "counts, peaks of 1500-2500";
    EXPECT_NEAR(f.model.umax, truth.umax, 0.02);
    for (double u = 0; u < 2.5; u += 0.05) EXPECT_NEAR(f.model.value(u), truth.value(u), 2e-3) << "u " << u;
    EXPECT_LT(worst_position_error(f, d), 2e-3) << "px";
    for (size_t i = 0; i < d.amp.size(); ++i) EXPECT_NEAR(f.amplitude[i] / d.amp[i], 1.0, 2e-3);
}

// The shapes the image fit may end on: the default and a narrow line's; not the
// degenerate ones it found before the checks (a delta at 0 over a lower plateau, seed
// 7's 1.3 px unit; a near-pole spike off the centre).
TEST(ShapeFromImages, KeepsToAShapeWithATop) {
    EXPECT_TRUE(line_shape_ok(default_fit().model));
    EXPECT_TRUE(line_shape_ok(rooted(-0.779, 0.463, 0.741, 1.602)));
    PeakModel delta;
    delta.c = {-8.334569e+11, 2.372508e+12, 1.0, 2.644367e+13, 1.252276e+13, 1.0};
    delta.umax = 1.6872;
    EXPECT_LT(delta.value(0.15), 0.9);
    EXPECT_FALSE(line_shape_ok(delta));
    PeakModel spike;
    spike.c = {-1.535804e-01, 4.810549e-01, 1.0, 1.397766e+01, -7.477342e+00, 1.0};
    spike.umax = 2.1354;
    EXPECT_FALSE(line_shape_ok(spike));
}

// A 1.3 px line is undersampled (two or three pixels carry it): from the 3 px start the
// fit reproduces every pixel (rms below 0.05 counts), but the shape is weakly determined
// by such samples (another member of the eq. 18 family, with slightly moved positions and
// rescaled amplitudes, fits them as well): positions within 0.05 px, not exactly.
TEST(ShapeFromImages, FitsAnUndersampledLineToAFewHundredthsOfAPixel) {
    const PeakModel truth = rooted(-0.779, 0.463, 0.741, 1.602);
    ASSERT_TRUE(line_shape_ok(truth));
    const Drawn d = draw_lines(truth, 120);
    const PeakModel start = default_fit().model;
    const ImageShapeFit held = fit_shape_from_images(d.lines, start, start.umax, start.umax, 0);
    const ImageShapeFit f = fit_shape_from_images(d.lines, start, 0.6, 3.95);
    ASSERT_TRUE(f.valid);
    EXPECT_GT(held.rms_counts, 100.0);
    EXPECT_LT(f.rms_counts, 0.05);
    EXPECT_NEAR(f.model.umax, truth.umax, 0.05);
    EXPECT_LT(worst_position_error(f, d), 0.05) << "px";
    EXPECT_GT(worst_position_error(f, d), 1e-3) << "if this now recovers exactly, tighten the test";
}

}  // namespace
}  // namespace iss::peakfit
