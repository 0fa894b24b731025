// The assignment rules of firmware/algo/ss411.c on the host (double, as the off-line
// reference builds them): the firmware's ss_assign_stray (eq. 5 and the sun's absolute
// line brightness, firmware/README.md "Stray light") and the paper's ss_assign, on
// images built from the sensor's spacings: each source's four lines as Gaussian-like
// profiles whose 5-pixel sums are the brightness the rule expects of the sun there
// (K x exposure x cos x Fresnel transmission, computed here from the physics, not from
// the firmware's table), segmented by ss_segment as the firmware does.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace ss_assign_test {
#define SS_REAL_DOUBLE
#include "../../firmware/algo/ss411.c"
#undef SS_REAL_DOUBLE
}  // namespace ss_assign_test

namespace {

using namespace ss_assign_test;

constexpr unsigned kExposure = 400;  // us
constexpr double kBg = 160;          // dark level, counts

struct Sensor {
    ss_params_t p{};
    ss_derived_t d{};
    Sensor() {
        ss_default_params(&p);
        ss_derive(&p, &d);
    }
    // The sun's fall-off (cos x Fresnel transmission relative to normal incidence) of the
    // outside direction at mean pair positions (m_x, m_y) (eqs. 15-16).
    double fall_off(double m_x, double m_y) const {
        const double u = (d.kx * m_x + p.rho_x) / p.h, w = (d.ky * m_y + p.rho_y) / p.h, q = u * u + w * w;
        const double n = p.n_glass, c2 = (1 - (n * n - 1) * q) / (1 + q);
        if (c2 <= 0) return 0;
        const double c = std::sqrt(c2), s2 = 1 - c2, ct = std::sqrt(1 - s2 / (n * n));
        const double rs = (c - n * ct) / (c + n * ct), rp = (n * c - ct) / (n * c + ct), r0 = (n - 1) / (n + 1);
        return c * (1 - (rs * rs + rp * rp) / 2) / (1 - r0 * r0);
    }
    // What the rule expects in the 5 pixels around a sun line there, counts.
    double expected(double m_x, double m_y) const {
        return SS_SUN_Q8_DEFAULT / 256.0 * kExposure * fall_off(m_x, m_y);
    }
};

// A line of 5-pixel sum `flux` centred at `c` (a Gaussian of 3 px FWHM, sampled).
void add_line(std::array<double, SS_PIXELS>& e, double c, double flux) {
    constexpr double kSigma = 3.0 / 2.3548;
    std::array<double, SS_PIXELS> prof{};
    for (int k = 0; k < SS_PIXELS; ++k) prof[k] = std::exp(-0.5 * (k - c) * (k - c) / (kSigma * kSigma));
    const int k0 = static_cast<int>(std::lround(c));
    double sum = 0;
    for (int k = std::max(0, k0 - 2); k <= std::min(SS_PIXELS - 1, k0 + 2); ++k) sum += prof[k];
    for (int k = 0; k < SS_PIXELS; ++k) e[k] += flux * prof[k] / sum;
}

// A source at mean pair positions (m_x, m_y) whose lines carry `scale` of what the rule
// expects of the sun there.
void add_source(std::array<double, SS_PIXELS>& e, const Sensor& s, double m_x, double m_y, double scale) {
    const double flux = scale * s.expected(m_x, m_y);
    add_line(e, m_x - s.d.sx_px / 2, flux);
    add_line(e, m_x + s.d.sx_px / 2, flux);
    add_line(e, m_y - s.d.sy_px / 2, flux);
    add_line(e, m_y + s.d.sy_px / 2, flux);
}

struct Frame {
    std::array<uint16_t, SS_PIXELS> image{};
    ss_peaks_t pk{};
    ss_assign_t as{};
    uint8_t fault = 0;
};

Frame assign(const Sensor& s, const std::array<double, SS_PIXELS>& e, uint16_t exposure = kExposure) {
    Frame f;
    uint16_t top = 0;
    for (int k = 0; k < SS_PIXELS; ++k) {
        f.image[k] = static_cast<uint16_t>(std::lround(std::min(4095.0, kBg + e[k])));
        top = std::max(top, f.image[k]);
    }
    ss_segment(f.image.data(), static_cast<uint16_t>(kBg), top, s.p.peak_pct, s.p.dip_pct, &f.pk);
    f.fault = ss_assign_stray(f.image.data(), static_cast<uint16_t>(kBg), &f.pk, &s.p, &s.d, SS_SUN_Q8_DEFAULT, exposure,
                              &f.as);
    return f;
}

// The pixels the assignment gave lines A, B, C, D.
std::vector<int> assigned(const Frame& f) {
    return {f.pk.index[f.as.phys[0]], f.pk.index[f.as.phys[1]], f.pk.index[f.as.phys[2]], f.pk.index[f.as.phys[3]]};
}

// The pixels of a source's lines A, B, C, D.
std::vector<int> lines(const Sensor& s, double m_x, double m_y) {
    return {static_cast<int>(std::lround(m_x - s.d.sx_px / 2)), static_cast<int>(std::lround(m_x + s.d.sx_px / 2)),
            static_cast<int>(std::lround(m_y - s.d.sy_px / 2)), static_cast<int>(std::lround(m_y + s.d.sy_px / 2))};
}

TEST(Ss411Assign, TheSunAloneAtAnyAngleIsItsOwnSet) {
    // on the axis, 45 and 62 deg off: the fall-off table follows cos x Fresnel
    Sensor s;
    for (const auto& m : std::vector<std::array<double, 2>>{{127, 127}, {160, 160}, {191, 127}}) {
        std::array<double, SS_PIXELS> e{};
        add_source(e, s, m[0], m[1], 1.0);
        const Frame f = assign(s, e);
        ASSERT_EQ(f.pk.count, 4);
        ASSERT_EQ(f.fault, SS_OK) << m[0] << " " << m[1] << " fall-off " << s.fall_off(m[0], m[1]);
        EXPECT_EQ(f.as.type, 0);
        EXPECT_EQ(assigned(f), lines(s, m[0], m[1]));
    }
}

TEST(Ss411Assign, LinesBrighterOrDimmerThanTheSunAreNoFix) {
    // the same four lines at 0.88 and 1.22 of the sun's brightness (outside -7 % / +15 %):
    // no set is kept (the paper's cases alone would take them)
    Sensor s;
    for (double scale : {0.88, 1.22}) {
        std::array<double, SS_PIXELS> e{};
        add_source(e, s, 140, 110, scale);
        const Frame f = assign(s, e);
        ASSERT_EQ(f.pk.count, 4);
        EXPECT_EQ(f.fault, SS_FAULT_SPACING) << scale;
        EXPECT_EQ(f.as.type, 255);
        ss_assign_t paper{};
        EXPECT_EQ(ss_assign(&f.pk, &s.d, s.p.spacing_tol_px, &paper), SS_OK);
    }
    for (double scale : {0.95, 1.12}) {
        std::array<double, SS_PIXELS> e{};
        add_source(e, s, 140, 110, scale);
        EXPECT_EQ(assign(s, e).fault, SS_OK) << scale;
    }
}

TEST(Ss411Assign, GlintOfHalfTheSunsIrradianceIsRejected) {
    // The sun 62 deg off and a glint 14 deg off at half its irradiance: on the array the
    // glint's lines are as bright as the sun's (0.5 x 0.97 against 0.48), and its set
    // matches the mask as well; eight peaks, the sun's four chosen.
    Sensor s;
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, 191, 127, 1.0);
    add_source(e, s, 110, 105, 0.5);  // 0.5 of the sun's expectation at its own direction
    ASSERT_NEAR(0.5 * s.expected(110, 105) / s.expected(191, 127), 1.01, 0.01);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 8);
    ASSERT_EQ(f.fault, SS_OK);
    EXPECT_EQ(f.as.type, 0);
    EXPECT_EQ(assigned(f), lines(s, 191, 127));
    ss_assign_t paper{};
    EXPECT_EQ(ss_assign(&f.pk, &s.d, s.p.spacing_tol_px, &paper), SS_FAULT_MANY_PEAKS);
}

TEST(Ss411Assign, AMixedSetThatMatchesByCoincidenceLosesToTheSunsSet) {
    // The glint at (90, 150): the set of the sun's x pair and the glint's y pair points
    // 23 px further off in y, where the sun's lines would be as bright as the glint's
    // are, so it is kept; but there the sun's x pair is brighter than 1.125 E, which
    // ranks it SS_STRAY_BRIGHT below the sun's own set (both pairs at E): the sun's
    // fix. (Before the penalty: two kept sets within the margin, no fix.)
    Sensor s;
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, 191, 127, 1.0);
    add_source(e, s, 90, 150, 0.5);
    const double mixed = 0.5 * s.expected(90, 150) / s.expected(191, 150);
    ASSERT_GT(mixed, 0.93);
    ASSERT_LT(mixed, 1.15);
    ASSERT_GT(s.expected(191, 127) / s.expected(191, 150), 1.125 * 1.02);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 8);
    ASSERT_EQ(f.fault, SS_OK);
    EXPECT_EQ(f.as.type, 0);
    EXPECT_EQ(assigned(f), lines(s, 191, 127));
}

TEST(Ss411Assign, AGlintAloneIsNeverTakenForTheSun) {
    // only the glint's four lines (the sun outside the field of the array): no fix
    Sensor s;
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, 90, 150, 0.5);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 4);
    EXPECT_EQ(f.fault, SS_FAULT_SPACING);
}

TEST(Ss411Assign, ASecondSetAsBrightAsTheSunsIsAmbiguous) {
    // two sources whose lines both match the sun's brightness at their directions (a
    // glint as bright as the sun): no fix rather than a guess
    Sensor s;
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, 191, 127, 1.0);
    add_source(e, s, 90, 150, 1.0);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 8);
    EXPECT_EQ(f.fault, SS_FAULT_AMBIGUOUS);
    EXPECT_EQ(f.as.type, 255);
}

TEST(Ss411Assign, ThreePeaksGiveTheOverlapType) {
    // lines A and C on one pixel (type 1): three peaks, the shared one left out of the
    // brightness test
    Sensor s;
    const double m_y = 140, m_x = m_y - s.d.sy_px / 2 + s.d.sx_px / 2;  // A = C
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, m_x, m_y, 1.0);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 3);
    ASSERT_EQ(f.fault, SS_OK);
    EXPECT_EQ(f.as.type, 1);
    const auto l = lines(s, m_x, m_y);
    EXPECT_EQ(assigned(f), l);
    ss_assign_t paper{};
    ASSERT_EQ(ss_assign(&f.pk, &s.d, s.p.spacing_tol_px, &paper), SS_OK);
    EXPECT_EQ(paper.type, 1);
}

TEST(Ss411Assign, AmongStrayPeaksTheSunsOverlapTypeIsNotPassedOverForAFourPeakSet) {
    // The sun with lines B and C on one peak (type 2) and a glint: beyond four peaks the
    // paper's preference for four distinct peaks would take a set mixing a sun pair and a
    // glint pair whenever one matches; here every set competes by its score, and a shared
    // peak must carry two lines (1.25 E).
    Sensor s;
    const double m_y = 150, m_x = m_y - s.d.sy_px / 2 - s.d.sx_px / 2;  // B = C
    std::array<double, SS_PIXELS> e{};
    add_source(e, s, m_x, m_y, 1.0);
    add_source(e, s, 100, 130, 0.5);
    const Frame f = assign(s, e);
    ASSERT_EQ(f.pk.count, 7);
    ASSERT_EQ(f.fault, SS_OK);
    EXPECT_EQ(f.as.type, 2);
    EXPECT_EQ(assigned(f), lines(s, m_x, m_y));
}

TEST(Ss411Assign, TooFewPeaksAndOutsideTheField) {
    Sensor s;
    std::array<double, SS_PIXELS> two{};
    add_line(two, 100, 3000);
    add_line(two, 133, 3000);
    EXPECT_EQ(assign(s, two).fault, SS_FAULT_FEW_PEAKS);
    // mean positions near the array's start: X = Y = -4.8 mm, beyond the critical angle;
    // lines as bright as the sun's on the axis
    std::array<double, SS_PIXELS> edge{};
    for (int k : lines(s, 22, 22)) add_line(edge, k, s.expected(127, 127));
    const Frame f = assign(s, edge);
    ASSERT_EQ(f.pk.count, 4);
    EXPECT_EQ(f.fault, SS_FAULT_SPACING);
}

TEST(Ss411Assign, LongExposuresScaleTheLineSums) {
    // The sun 73 deg off at 1.6 ms: K x exposure (35,460 counts) above 2^15, so E and the
    // line sums are scaled alike; the same lines at twice the exposure are not the sun's.
    Sensor s;
    const double m_x = 200, m_y = 127;
    ASSERT_GT(SS_SUN_Q8_DEFAULT / 256.0 * 1600, 32768.0);
    ASSERT_LT(s.fall_off(m_x, m_y), 0.3);
    std::array<double, SS_PIXELS> e{};
    const double flux = SS_SUN_Q8_DEFAULT / 256.0 * 1600 * s.fall_off(m_x, m_y);
    for (int k : lines(s, m_x, m_y)) add_line(e, k, flux);
    const Frame f = assign(s, e, 1600);
    ASSERT_EQ(f.pk.count, 4);
    EXPECT_EQ(f.fault, SS_OK);
    EXPECT_EQ(assigned(f), lines(s, m_x, m_y));
    EXPECT_EQ(assign(s, e, 3200).fault, SS_FAULT_SPACING);
}

}  // namespace
