// The assignment rules of firmware/algo/ss411.c on the host (double, as the off-line
// reference builds them): the firmware's ss_assign (eq. 5 over the paper's cases) and the
// stray-light ss_assign_stray (firmware/README.md, "Stray light"), on peak lists built
// from the sensor's spacings.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace ss_assign_test {
#define SS_REAL_DOUBLE
#include "../../firmware/algo/ss411.c"
#undef SS_REAL_DOUBLE
}  // namespace ss_assign_test

namespace {

using namespace ss_assign_test;

struct Sensor {
    ss_params_t p{};
    ss_derived_t d{};
    Sensor() {
        ss_default_params(&p);
        ss_derive(&p, &d);
    }
};

// A peak list from (pixel, value) pairs, sorted by pixel as the segmentation stores them.
ss_peaks_t peaks(std::vector<std::pair<int, int>> v) {
    std::sort(v.begin(), v.end());
    ss_peaks_t pk{};
    pk.count = static_cast<uint8_t>(v.size());
    for (size_t i = 0; i < v.size() && i < SS_MAX_PEAKS; ++i) {
        pk.index[i] = static_cast<uint8_t>(v[i].first);
        pk.value[i] = static_cast<uint16_t>(v[i].second);
    }
    return pk;
}

// The four lines of a source at mean pair positions (m_x, m_y), pixels, rounded.
std::vector<std::pair<int, int>> lines(const Sensor& s, double m_x, double m_y, int value) {
    return {{static_cast<int>(std::lround(m_x - s.d.sx_px / 2)), value},
            {static_cast<int>(std::lround(m_x + s.d.sx_px / 2)), value},
            {static_cast<int>(std::lround(m_y - s.d.sy_px / 2)), value},
            {static_cast<int>(std::lround(m_y + s.d.sy_px / 2)), value}};
}

std::vector<std::pair<int, int>> operator+(std::vector<std::pair<int, int>> a, const std::vector<std::pair<int, int>>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
}

// The pixels the assignment gave lines A, B, C, D.
std::vector<int> assigned(const ss_peaks_t& pk, const ss_assign_t& as) {
    return {pk.index[as.phys[0]], pk.index[as.phys[1]], pk.index[as.phys[2]], pk.index[as.phys[3]]};
}

TEST(Ss411Assign, FourCleanPeaksBothRulesAgree) {
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 150, 100, 1600));
    ss_assign_t a{}, b{};
    ASSERT_EQ(ss_assign(&pk, &s.d, s.p.spacing_tol_px, &a), SS_OK);
    ASSERT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &b), SS_OK);
    EXPECT_EQ(a.type, 0);
    EXPECT_EQ(b.type, 0);
    EXPECT_EQ(assigned(pk, a), assigned(pk, b));
    EXPECT_EQ(assigned(pk, b), (std::vector<int>{133, 167, 94, 106}));
}

TEST(Ss411Assign, EvenlySpacedFourPeaksAreTypeZeroNotAnOverlapReading) {
    // 110 121 132 143: the x pair around the y pair; the types 1 and 4 readings fit too
    // but leave a peak out and are subsets of the type 0 set: no ambiguity.
    Sensor s;
    const ss_peaks_t pk = peaks({{110, 2600}, {121, 2650}, {132, 2580}, {143, 2620}});
    ss_assign_t as{};
    ASSERT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_OK);
    EXPECT_EQ(as.type, 0);
    EXPECT_EQ(assigned(pk, as), (std::vector<int>{110, 143, 121, 132}));
}

TEST(Ss411Assign, ThreePeaksGiveTheOverlapType) {
    // A and C on one physical peak (type 1): x pair 100-133, y pair 100-111
    Sensor s;
    const ss_peaks_t pk = peaks({{100, 4200}, {111, 2500}, {133, 2550}});
    ss_assign_t a{}, b{};
    ASSERT_EQ(ss_assign(&pk, &s.d, s.p.spacing_tol_px, &a), SS_OK);
    ASSERT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &b), SS_OK);
    EXPECT_EQ(a.type, 1);
    EXPECT_EQ(b.type, 1);
    EXPECT_EQ(assigned(pk, b), (std::vector<int>{100, 133, 100, 111}));
}

TEST(Ss411Assign, GlintOfHalfTheBrightnessIsRejected) {
    // The sun on the axis (m = 127) and a glint 40 deg off at half the sun's irradiance:
    // its lines are 0.5 x cos 40 deg = 0.38 of the sun's. Eight peaks: the firmware's
    // rule gives up, the stray-light rule picks the sun's four.
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 127, 127, 2600) + lines(s, 100, 160, 990));
    ASSERT_EQ(pk.count, 8);
    ss_assign_t a{}, b{};
    EXPECT_EQ(ss_assign(&pk, &s.d, s.p.spacing_tol_px, &a), SS_FAULT_MANY_PEAKS);
    ASSERT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &b), SS_OK);
    EXPECT_EQ(b.type, 0);
    EXPECT_EQ(assigned(pk, b), (std::vector<int>{110, 144, 121, 133}));
}

TEST(Ss411Assign, GlintAsBrightAsTheSunAfterTheFallOffIsAmbiguous) {
    // The same geometry with the glint's lines 0.8 of the sun's: over cos 40 deg it is
    // as bright a source as the sun (within the factor 1.5): no fix rather than a guess.
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 127, 127, 2600) + lines(s, 100, 160, 2080));
    ss_assign_t as{};
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_FAULT_AMBIGUOUS);
    EXPECT_EQ(as.type, 255);
}

TEST(Ss411Assign, GlintBrighterThanTheSunsLinesIsNeverTakenForTheSun) {
    // The sun 70 deg off axis (its lines dimmed by the cosine and the Fresnel loss) and a
    // glint of half its irradiance 34 deg off: the glint's raw lines are 1.4 times the
    // sun's. The glint's own set is 1.7 times dimmer than the sun once the fall-off is
    // taken out, but a set mixing the glint's x pair with the sun's y pair comes within
    // the factor 1.5 of the sun: no fix, and never the glint's direction.
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 85, 185, 1300) + lines(s, 150, 100, 1850));
    ss_assign_t as{};
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_FAULT_AMBIGUOUS);
    // with the glint's raw lines at 700, the mixed sets' pairs differ by more than 1.5 and
    // are no candidates: the sun's own set is taken
    const ss_peaks_t dimmer = peaks(lines(s, 85, 185, 1300) + lines(s, 150, 100, 700));
    ASSERT_EQ(ss_assign_stray(&dimmer, &s.p, &s.d, &as), SS_OK);
    EXPECT_EQ(assigned(dimmer, as), (std::vector<int>{68, 102, 179, 191}));
}

TEST(Ss411Assign, BrightPeakLeftUnexplainedMeansNoFix) {
    // Only a dim set matches the mask; a much brighter peak fits no pair: the sun's
    // lines did not make a set, and the dim set is not reported as the sun.
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 127, 127, 900) + std::vector<std::pair<int, int>>{{200, 3000}});
    ss_assign_t as{};
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_FAULT_AMBIGUOUS);
}

TEST(Ss411Assign, PairsOfInconsistentBrightnessAreNotASet) {
    // an x pair at 2600 and a y pair at 1000 (ratio 2.6 > 1.5), and a stray peak that
    // fits no pair: no candidate
    Sensor s;
    const ss_peaks_t pk = peaks({{110, 2600}, {144, 2600}, {180, 1000}, {191, 1000}, {240, 900}});
    ss_assign_t as{};
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_FAULT_SPACING);
}

TEST(Ss411Assign, UpToFourPeaksFollowThePapersCasesThenTheBrightnessTest) {
    // the same four peaks alone: the stray-light rule takes ss_assign's choice (the paper's
    // cases, the firmware's behaviour on clean images) and then rejects it, as a pair 2.6
    // times dimmer than the other is no sun's (a glint line taken for a sun line)
    Sensor s;
    const ss_peaks_t pk = peaks({{110, 2600}, {144, 2600}, {180, 1000}, {191, 1000}});
    ss_assign_t a{}, b{};
    EXPECT_EQ(ss_assign(&pk, &s.d, s.p.spacing_tol_px, &a), SS_OK);
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &b), SS_FAULT_AMBIGUOUS);
}

TEST(Ss411Assign, TooFewPeaksAndNoMatch) {
    Sensor s;
    ss_assign_t as{};
    const ss_peaks_t two = peaks({{100, 2000}, {133, 2000}});
    EXPECT_EQ(ss_assign_stray(&two, &s.p, &s.d, &as), SS_FAULT_FEW_PEAKS);
    const ss_peaks_t none = peaks({{20, 2000}, {90, 2000}, {160, 2000}, {200, 2000}, {230, 2000}});
    EXPECT_EQ(ss_assign_stray(&none, &s.p, &s.d, &as), SS_FAULT_SPACING);
    EXPECT_EQ(ss_assign(&none, &s.d, s.p.spacing_tol_px, &as), SS_FAULT_MANY_PEAKS);
}

TEST(Ss411Assign, SetOutsideTheFieldIsNoCandidate) {
    // mean positions near the array's start: X = Y = -4.8 mm, beyond the critical angle
    Sensor s;
    const ss_peaks_t pk = peaks(lines(s, 20, 20, 2600) + std::vector<std::pair<int, int>>{{240, 900}});
    ss_assign_t as{};
    EXPECT_EQ(ss_assign_stray(&pk, &s.p, &s.d, &as), SS_FAULT_SPACING);
}

}  // namespace
