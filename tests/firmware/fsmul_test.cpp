// The firmware's two float multiplies, asm/fsmul.asm and firmware/float/fsmul.c, run
// on the simulated C8051F411 (CIP-51 timing) and called exactly as SDCC-compiled code
// calls ___fsmul: over a million operand pairs each, every result checked against the
// contract model (bit-exact IEEE for normal results), which is itself checked against
// the host's IEEE multiply; plus the cycles per call, and the C source on the host.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "firmware/fsmul_rig.h"

extern "C" float fsmul_c(float a, float b);

namespace iss::fsmul {
namespace {

struct Pair {
    uint32_t a, b;
};

const Build& build_of(Impl impl) {
    static std::map<Impl, Build> cache;
    auto it = cache.find(impl);
    if (it == cache.end()) it = cache.emplace(impl, build(impl, ISS_SOURCE_DIR)).first;
    return it->second;
}

std::string hex(uint32_t v) {
    char s[16];
    std::snprintf(s, sizeof s, "0x%08X", v);
    return s;
}

// ---- operand sets

std::vector<Pair> uniform_pairs(size_t n, uint64_t seed) {
    Operands g(seed);
    std::vector<Pair> v(n);
    for (auto& p : v) std::tie(p.a, p.b) = g.uniform_pair();
    return v;
}

std::vector<Pair> typical_pairs(size_t n, uint64_t seed) {
    Operands g(seed);
    std::vector<Pair> v(n);
    for (auto& p : v) std::tie(p.a, p.b) = g.typical_pair();
    return v;
}

uint32_t with_exp(uint32_t mantissa_and_sign, int e) { return (mantissa_and_sign & (kSign | kMantissa)) | static_cast<uint32_t>(e) << 23; }

// Deterministic edge cases: identities, powers of two, extreme mantissas, products at
// and across binade boundaries, exact ties, the ambiguity window of the asm's
// truncated product, zeros, denormals, infinities, NaNs, and results at the underflow
// and overflow thresholds.
std::vector<Pair> edge_pairs() {
    std::vector<Pair> v;
    Operands g(7);
    const uint32_t one = 0x3F800000, m_one = 0xBF800000;
    const std::vector<uint32_t> specials = {
        0x00000000, 0x80000000,              // +-0
        0x00000001, 0x807FFFFF, 0x00400000,  // denormals
        0x7F800000, 0xFF800000,              // +-inf
        0x7FC00000, 0xFFFFFFFF, 0x7F800001,  // NaNs
        0x00800000, 0x80800000,              // +-FLT_MIN
        0x7F7FFFFF, 0xFF7FFFFF,              // +-FLT_MAX
        one, m_one, 0x40000000, 0x3F000000, 0x3FFFFFFF, 0x3F800001, 0x3FC00000, 0x40490FDB,
    };
    for (uint32_t a : specials)
        for (uint32_t b : specials) v.push_back({a, b});
    for (int i = 0; i < 300; ++i) {
        const uint32_t x = g.normal(1, 254);
        for (uint32_t s : specials) {
            v.push_back({x, s});
            v.push_back({s, x});
        }
    }
    // Powers of two and all-ones / all-zeros mantissas across exponents.
    for (int ea = 1; ea <= 254; ea += 3)
        for (int eb = 1; eb <= 254; eb += 5) {
            v.push_back({with_exp(0, ea), with_exp(0, eb)});
            v.push_back({with_exp(kMantissa, ea), with_exp(kMantissa, eb)});
            v.push_back({with_exp(kSign | kMantissa, ea), with_exp(0x400000, eb)});
        }
    // Products just below and at 2 and 4 (round up into the next binade or not):
    // b = the float nearest 2/a, 4/a and its neighbours.
    for (int i = 0; i < 4000; ++i) {
        const uint32_t a = with_exp(g.bits(), kBias);
        for (double k : {2.0, 4.0}) {
            const uint32_t b0 = bits_of(static_cast<float>(k / static_cast<double>(float_of(a))));
            for (int d = -2; d <= 2; ++d) v.push_back({a, b0 + static_cast<uint32_t>(d)});
        }
    }
    // Exact ties: odd p, q with p*q of 25 or 26 significant bits, the discarded part
    // exactly half an ulp (25 bits: the last bit; 26 bits: the last two bits are 10).
    std::uniform_int_distribution<uint32_t> small(2049, 8191);
    int ties = 0;
    while (ties < 6000) {
        const uint64_t p = small(g.rng()) | 1, q = (small(g.rng()) | 1) * ((g.bits() & 1) ? 1 : 2);
        const uint64_t pq = p * q;
        const int bits = static_cast<int>(std::bit_width(pq));
        const bool tie = (bits == 25 && (pq & 1)) || (bits == 26 && (pq & 3) == 2);
        if (!tie) continue;
        auto to_float = [&](uint64_t x) {
            const int nb = static_cast<int>(std::bit_width(x));
            const uint32_t mant = static_cast<uint32_t>((x << (24 - nb)) & kMantissa);
            return mant | static_cast<uint32_t>(kBias + nb - 1) << 23;
        };
        const uint32_t a = to_float(p), b = to_float(q);
        const int da = static_cast<int>(g.bits() % 60) - 30, db = static_cast<int>(g.bits() % 60) - 30;
        v.push_back({with_exp(a | (g.bits() & kSign), exponent_of(a) + da), with_exp(b, exponent_of(b) + db)});
        ++ties;
    }
    // The asm's truncated product leaves the rounding decision to an exact slow path
    // when product bits 23..16 (or 22..15) are near half: search such pairs.
    int near = 0;
    while (near < 8000) {
        const uint32_t a = g.normal(100, 154), b = g.normal(100, 154);
        const uint64_t p = static_cast<uint64_t>((a & kMantissa) | kHidden) * ((b & kMantissa) | kHidden);
        const uint32_t t2 = (p >> 47) ? static_cast<uint32_t>(p >> 16) & 0xFF : static_cast<uint32_t>(p >> 15) & 0xFF;
        if (t2 < 0x7A || t2 > 0x84) continue;
        v.push_back({a, b});
        ++near;
    }
    // Rounding carries out of the mantissa into the exponent (b the float nearest 2/a or
    // 4/a and its neighbours, so that the product rounds up to the next binade or stays
    // just below it) at every result exponent, the extreme ones included: 254 -> 255
    // (rounds up to infinity), 0 -> 1 (tininess after rounding: FLT_MIN or zero).
    for (int e = -1; e <= 256; ++e) {
        for (int k = 0; k < 6; ++k) {
            const uint32_t a = with_exp(g.bits(), kBias);
            for (double target : {2.0, 4.0}) {
                const uint32_t b0 = bits_of(static_cast<float>(target / static_cast<double>(float_of(a))));
                // a x b0 is near 2 (e = 128 + 1) or 4: move the result exponent to e by
                // splitting the shift between the two operands.
                const int shift = e - (target == 2.0 ? kBias + 1 : kBias + 2);
                const int ea = kBias + shift / 2, eb = exponent_of(b0) + shift - shift / 2;
                if (ea < 1 || ea > 254 || eb < 1 || eb > 254) continue;
                for (int d = -2; d <= 2; ++d)
                    v.push_back({with_exp(a ^ (g.bits() & kSign), ea), with_exp(b0 + static_cast<uint32_t>(d), eb)});
            }
        }
    }
    // Mantissa bytes 0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF in every position (with the
    // hidden bit: the top byte 0x80, 0x81, 0xFF, 0xFE): every carry of the byte products'
    // sums, taken and not taken, in both implementations.
    {
        const uint8_t lo[] = {0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF};
        const uint8_t hi[] = {0x00, 0x01, 0x7F, 0x7E};
        for (uint8_t a2 : hi)
            for (uint8_t a1 : lo)
                for (uint8_t a0 : lo)
                    for (uint8_t b2 : hi)
                        for (uint8_t b1 : lo)
                            for (uint8_t b0 : lo) {
                                if ((a0 ^ b1 ^ a1 ^ b0) & 1) continue;  // a quarter of the combinations
                                const uint32_t a = static_cast<uint32_t>(a2) << 16 | a1 << 8 | a0;
                                const uint32_t b = static_cast<uint32_t>(b2) << 16 | b1 << 8 | b0;
                                v.push_back({with_exp(a, 100 + (a0 & 15)), with_exp(b, 150 - (b1 & 15))});
                            }
    }
    // Results at the underflow threshold: exponent sums 124..130 with mantissas near
    // the binade ends (rounding up into 2^-126 and the tininess-after-rounding cases).
    // And at the overflow threshold: sums 378..383.
    for (int i = 0; i < 20000; ++i) {
        const int sum = (i & 1) ? 124 + static_cast<int>(g.bits() % 7) : 378 + static_cast<int>(g.bits() % 6);
        const int ea = 1 + static_cast<int>(g.bits() % 253);
        int eb = sum - ea;
        if (eb < 1 || eb > 254) continue;
        uint32_t a = g.bits(), b = g.bits();
        if (i % 3 == 0) b = bits_of(static_cast<float>(2.0 / static_cast<double>(float_of(with_exp(a, kBias)))));
        if (i % 3 == 1) b = bits_of(static_cast<float>(1.0 / static_cast<double>(float_of(with_exp(a, kBias)))));
        v.push_back({with_exp(a, ea), with_exp(b, eb)});
    }
    return v;
}

// ---- the reference model against the host's IEEE multiply

TEST(FsmulReference, MatchesHostIeeeOnNormalResults) {
    std::vector<Pair> all = uniform_pairs(200000, 11);
    for (const auto& p : typical_pairs(200000, 12)) all.push_back(p);
    for (const auto& p : edge_pairs()) all.push_back(p);
    size_t checked = 0;
    for (const auto& p : all) {
        const int ea = exponent_of(p.a), eb = exponent_of(p.b);
        if (ea == 0 || ea == 255 || eb == 0 || eb == 255) continue;
        const float h = float_of(p.a) * float_of(p.b);
        const uint32_t r = reference(p.a, p.b), hb = bits_of(h);
        const float ah = std::fabs(h);
        if (std::isinf(h)) {
            ASSERT_EQ(r, hb) << hex(p.a) << " * " << hex(p.b);
        } else if (ah == FLT_MIN) {
            // Exact product in [2^-126 - 2^-150, 2^-126): IEEE rounds it to FLT_MIN on
            // the denormal grid; rounded to 24 bits it reaches 2^-126 only from
            // 2^-126 - 2^-151 up, below that the model flushes it to zero.
            ASSERT_TRUE(r == hb || r == (hb & kSign)) << hex(p.a) << " * " << hex(p.b);
        } else if (ah < FLT_MIN) {
            ASSERT_EQ(r, hb & kSign) << hex(p.a) << " * " << hex(p.b);
        } else {
            ASSERT_EQ(r, hb) << hex(p.a) << " * " << hex(p.b);
        }
        ++checked;
    }
    EXPECT_GT(checked, 400000u);
}

// The edge set reaches the boundaries it is meant to: products below 2^128 that round up
// to infinity, products below 2^-126 that round up to FLT_MIN, and exact ties (the exact
// product in double: 48 significant bits fit its 53).
TEST(FsmulReference, EdgeSetReachesTheBoundaries) {
    size_t to_inf = 0, to_min = 0, flushed = 0, ties = 0;
    for (const auto& p : edge_pairs()) {
        const int ea = exponent_of(p.a), eb = exponent_of(p.b);
        if (ea == 0 || ea == 255 || eb == 0 || eb == 255) continue;
        const double x = std::fabs(static_cast<double>(float_of(p.a)) * static_cast<double>(float_of(p.b)));
        const uint32_t r = reference(p.a, p.b) & ~kSign;
        if (x < std::ldexp(1.0, 128) && r == kInf) ++to_inf;
        if (x < std::ldexp(1.0, -126) && r == 0x00800000u) ++to_min;
        if (x < std::ldexp(1.0, -126) && x > std::ldexp(1.0, -127) && r == 0) ++flushed;
        const double m = std::ldexp(x, -std::ilogb(x) + 23);  // the product scaled to [2^23, 2^24)
        if (m - std::floor(m) == 0.5) ++ties;
    }
    EXPECT_GT(to_inf, 10u);
    EXPECT_GT(to_min, 10u);
    EXPECT_GT(flushed, 10u);
    EXPECT_GT(ties, 1000u);
}

TEST(FsmulReference, ZeroDenormalAndGarbageInputs) {
    EXPECT_EQ(reference(0x80000000, 0x3F800000), 0x80000000u);          // -0 * 1 = -0
    EXPECT_EQ(reference(0x00000001, 0xBF800000), 0x80000000u);          // denormal flushed
    EXPECT_EQ(reference(0x00000000, 0x7F800000), 0x00000000u);          // 0 * inf = +0
    EXPECT_EQ(reference(0x7F800000, 0x3F800000), 0x7F800000u);          // inf * 1 = inf
    EXPECT_EQ(reference(0x7F800000, 0x3F000000), 0x7F000000u);          // inf * 0.5: 2^127
    EXPECT_EQ(reference(0x7FC00000, 0xBF800000), 0xFF800000u);          // NaN * -1 = -inf
    EXPECT_EQ(reference(0x7F7FFFFF, 0x40000000), 0x7F800000u);          // overflow
    EXPECT_EQ(reference(0x00800000, 0x3F000000), 0x00000000u);          // 2^-127: flushed
    EXPECT_EQ(reference(0x00FFFFFF, 0x3F000000), 0x00000000u);          // 0xFFFFFF x 2^-150: flushed
    EXPECT_EQ(reference(0x00FFFFFF, 0x3F000001), 0x00800000u);          // rounds up to 2^-126
}

// ---- the faithful model: every result one of the two floats around the exact product

// Mantissas (hidden bit set) whose bytes take the values that decide the bounds: the
// dropped part D of asm/fsmulf.asm is largest with a0 = a1 = b0 = 0xFF, a2*b2 = 0x8000 is
// the switch between its two sums, exact products end in zero bytes.
std::vector<Pair> faithful_edge_pairs() {
    std::vector<Pair> v;
    const uint8_t lo[] = {0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF};
    const uint8_t top[] = {0x80, 0x81, 0xB4, 0xB5, 0xB6, 0xC0, 0xFE, 0xFF};
    for (uint8_t a2 : top)
        for (uint8_t b2 : top)
            for (uint8_t a1 : lo)
                for (uint8_t a0 : lo)
                    for (uint8_t b1 : lo)
                        for (uint8_t b0 : lo) {
                            const uint32_t a = (static_cast<uint32_t>(a2 & 0x7F) << 16) | a1 << 8 | a0;
                            const uint32_t b = (static_cast<uint32_t>(b2 & 0x7F) << 16) | b1 << 8 | b0;
                            v.push_back({with_exp(a, kBias), with_exp(b, kBias)});
                        }
    // every pair of top bytes, around the a2*b2 = 0x8000 switch and at the extremes
    for (uint32_t a2 = 0x80; a2 <= 0xFF; ++a2)
        for (uint32_t b2 = 0x80; b2 <= 0xFF; ++b2)
            for (uint32_t rest : {0x0000u, 0xFFFFu, 0x00FFu, 0xFF00u}) {
                v.push_back({with_exp((a2 & 0x7F) << 16 | rest, kBias), with_exp((b2 & 0x7F) << 16 | rest, kBias)});
                v.push_back({with_exp((a2 & 0x7F) << 16 | rest, kBias), with_exp((b2 & 0x7F) << 16 | (rest ^ 0xFFFF), kBias)});
            }
    return v;
}

TEST(FsmulFaithfulModel, EveryResultBracketsTheExactProduct) {
    std::vector<Pair> all = uniform_pairs(2000000, 31);
    for (const auto& p : typical_pairs(2000000, 32)) all.push_back(p);
    for (const auto& p : edge_pairs()) all.push_back(p);
    for (const auto& p : faithful_edge_pairs()) all.push_back(p);
    // exact products (small integers times powers of two): returned exactly
    Operands g(33);
    for (int i = 0; i < 200000; ++i) {
        const float x = static_cast<float>(1 + g.bits() % 4096), y = static_cast<float>(1 + g.bits() % 4096);
        all.push_back({bits_of(std::ldexp(x, static_cast<int>(g.bits() % 40) - 20)), bits_of(y)});
    }
    size_t correctly_rounded = 0, exact = 0;
    int failures = 0;
    for (const auto& p : all) {
        const uint32_t r = reference_faithful(p.a, p.b);
        if (!is_faithful(p.a, p.b, r)) {
            ADD_FAILURE() << hex(p.a) << " * " << hex(p.b) << " = " << hex(r) << " is not faithful";
            if (++failures >= 10) break;
        }
        correctly_rounded += r == reference(p.a, p.b);
        const int ea = exponent_of(p.a), eb = exponent_of(p.b);
        if (ea != 0 && eb != 0 && ea != 255 && eb != 255) {
            const double x = static_cast<double>(float_of(p.a)) * static_cast<double>(float_of(p.b));
            if (static_cast<double>(static_cast<float>(x)) == x && std::isnormal(static_cast<float>(x))) {
                ++exact;
                EXPECT_EQ(r, bits_of(static_cast<float>(x))) << hex(p.a) << " * " << hex(p.b) << ": exact product";
            }
        }
    }
    std::cout << "[fsmul] faithful model: " << all.size() << " pairs, " << correctly_rounded
              << " equal to the correctly rounded product, " << exact << " exact products returned exactly\n";
    EXPECT_GT(exact, 150000u);
}

// The checker itself rejects what is not faithful: the correctly rounded neighbours off by
// one unit, and the truncated and the rounded-up value of an exact product.
TEST(FsmulFaithfulModel, CheckerRejectsTwoUnitsAndInexactExactProducts) {
    const uint32_t three = 0x40400000, pi = 0x40490FDB;
    const uint32_t r = reference(three, pi);  // 9.424778: inexact
    EXPECT_TRUE(is_faithful(three, pi, r));
    EXPECT_TRUE(is_faithful(three, pi, r + 1) || is_faithful(three, pi, r - 1));
    EXPECT_FALSE(is_faithful(three, pi, r + 1) && is_faithful(three, pi, r - 1));
    EXPECT_FALSE(is_faithful(three, pi, r + 2));
    EXPECT_FALSE(is_faithful(three, pi, r - 2));
    EXPECT_TRUE(is_faithful(0x3FC00000, 0x3FC00000, 0x40100000));   // 1.5 x 1.5 = 2.25
    EXPECT_FALSE(is_faithful(0x3FC00000, 0x3FC00000, 0x40100001));
    EXPECT_FALSE(is_faithful(0x3FC00000, 0x3FC00000, 0x400FFFFF));
    EXPECT_EQ(reference_faithful(0x3FC00000, 0x3FC00000), 0x40100000u);
    EXPECT_EQ(reference_faithful(0x3F800000, 0x3F800000), 0x3F800000u);  // 1 x 1 (the < 2 sum)
    EXPECT_EQ(reference_faithful(0x80000000, 0x3F800000), 0x80000000u);
    EXPECT_EQ(reference_faithful(0x7F7FFFFF, 0x40000000), 0x7F800000u);
}

// ---- the implementations on the simulator

struct Stats {
    uint64_t n = 0, sum = 0;
    uint32_t min = UINT32_MAX, max = 0;
    void add(uint32_t c) {
        ++n;
        sum += c;
        min = std::min(min, c);
        max = std::max(max, c);
    }
    double mean() const { return n ? static_cast<double>(sum) / static_cast<double>(n) : 0.0; }
};

// IRAM the asm routines must leave alone: everything but bank 0's R0-R7 and the stack
// above the argument (return address, the rare paths' pushes). The C version keeps its
// frame on the stack and SDCC's _bp in DSEG, so this holds for the asm only.
bool iram_kept(const std::array<uint8_t, 256>& before, const Rig& rig) {
    const auto now = rig.machine().cpu().iram();
    for (unsigned i = 8; i <= Rig::kFrame + 4u; ++i)
        if (now[i] != before[i]) return false;
    return true;
}

// Runs every pair through ___fsmul; returns the cycle statistics. Stops at the first
// few mismatches.
Stats run_all(Rig& rig, Impl impl, const std::vector<Pair>& pairs, const char* what, bool check_iram = false) {
    Stats s;
    int failures = 0;
    std::array<uint8_t, 256> before{};
    const auto iram = rig.machine().cpu().iram();
    for (const auto& p : pairs) {
        if (check_iram) std::copy(iram.begin(), iram.end(), before.begin());
        const Rig::Call c = rig.call(p.a, p.b);
        if (check_iram) {
            for (unsigned i = 0; i < 4; ++i) before[Rig::kFrame + 1 + i] = static_cast<uint8_t>(p.b >> (8 * i));
        }
        const uint32_t want = model(impl, p.a, p.b);
        const bool kept = !check_iram || iram_kept(before, rig);
        if (c.bits != want || !c.frame_ok || !kept) {
            ADD_FAILURE() << what << ": " << hex(p.a) << " * " << hex(p.b) << " = " << hex(c.bits) << ", expected "
                          << hex(want) << (c.frame_ok ? "" : " (stack frame or register bank disturbed)")
                          << (kept ? "" : " (IRAM outside the frame written)");
            if (++failures >= 10) break;
        }
        s.add(c.cycles);
    }
    return s;
}

void report(const char* impl, const char* set, const Stats& s) {
    std::cout << "[fsmul] " << impl << ", " << set << ": " << s.n << " calls, clocks per call mean " << s.mean()
              << " min " << s.min << " max " << s.max << "\n";
}

constexpr size_t kUniformPairs = 600000;
constexpr size_t kTypicalPairs = 400000;

class FsmulSim : public ::testing::TestWithParam<Impl> {};

TEST_P(FsmulSim, UniformNormalOperands) {
    Rig rig(build_of(GetParam()));
    const Stats s = run_all(rig, GetParam(), uniform_pairs(kUniformPairs, 1), "uniform");
    report(to_string(GetParam()), "uniform normal operands", s);
    EXPECT_EQ(s.n, kUniformPairs);
}

TEST_P(FsmulSim, TypicalAlgorithmOperands) {
    Rig rig(build_of(GetParam()));
    const Stats s = run_all(rig, GetParam(), typical_pairs(kTypicalPairs, 2), "typical");
    report(to_string(GetParam()), "operands within 2^+-24", s);
    EXPECT_EQ(s.n, kTypicalPairs);
}

TEST_P(FsmulSim, EdgeCases) {
    Rig rig(build_of(GetParam()));
    std::vector<Pair> pairs = edge_pairs();
    // and the faithful routine's bounds: its rare carries of T4 into T5 (rip_n1, rip_n2,
    // rip_u1, rip_u2) are taken about 200 times in this set
    for (const auto& p : faithful_edge_pairs()) pairs.push_back(p);
    const Stats s = run_all(rig, GetParam(), pairs, "edge", GetParam() != Impl::C);
    report(to_string(GetParam()), "edge cases", s);
    EXPECT_EQ(s.n, pairs.size());
}

// SDCC-compiled callers (the harness's xr[i] = xa[i] * xb[i] loop) get the same results:
// the calling convention and the stack clean-up agree.
TEST_P(FsmulSim, CalledFromSdccCompiledLoop) {
    Rig rig(build_of(GetParam()));
    std::vector<Pair> pairs = uniform_pairs(kBatchPairs * 6, 3);
    const std::vector<Pair> edges = edge_pairs();
    for (size_t i = 0; i < kBatchPairs * 4; ++i) pairs.push_back(edges[(i * 7919) % edges.size()]);
    std::vector<uint32_t> a(kBatchPairs), b(kBatchPairs), r(kBatchPairs);
    for (size_t base = 0; base < pairs.size(); base += kBatchPairs) {
        for (unsigned i = 0; i < kBatchPairs; ++i) {
            a[i] = pairs[base + i].a;
            b[i] = pairs[base + i].b;
        }
        rig.batch(a.data(), b.data(), r.data(), kBatchPairs);
        for (unsigned i = 0; i < kBatchPairs; ++i)
            ASSERT_EQ(r[i], model(GetParam(), a[i], b[i])) << hex(a[i]) << " * " << hex(b[i]);
    }
}

INSTANTIATE_TEST_SUITE_P(Impls, FsmulSim, ::testing::Values(Impl::Asm, Impl::AsmFaithful, Impl::C),
                         [](const auto& info) {
                             return info.param == Impl::Asm ? "Asm" : info.param == Impl::C ? "C" : "AsmFaithful";
                         });


// ---- clocks per call (CIP-51 Table 10.1, LCALL and RET included)

// One call per path through asm/fsmul.asm, with the exponent sum below 256 unless
// stated: the exact count pins the path's cost.
TEST(FsmulTiming, AsmClocksPerPath) {
    Rig rig(build_of(Impl::Asm));
    struct Case {
        const char* path;
        uint32_t a, b, clocks;
    } cases[] = {
        {"normalised, round down", 0xB915FB04, 0x46662406, 185},
        {"normalised, round up", 0xB76F326C, 0xC6910FAF, 191},
        {"not normalised, round down (1 x 1)", 0x3F800000, 0x3F800000, 196},
        {"not normalised, round up", 0x440EAF66, 0xB8A92A29, 203},
        {"normalised, rounding bits near half: exact low part", 0xB46A0266, 0xC8126141, 254},
        {"exact tie, 4097 x 4097 = 2^24 + 2^13 + 1", 0x45800800, 0x45800800, 279},
        {"exponent sum >= 256", 0x43923456, 0x43345678, 201},
        {"a = -0", 0x80000000, 0x40400000, 33},
        {"b = -0", 0x40400000, 0x80000000, 55},
        {"overflow: FLT_MAX x 2", 0x7F7FFFFF, 0x40000000, 74},
        {"boundary exponent sum 381: FLT_MAX x 1", 0x7F7FFFFF, 0x3F800000, 248},
        {"boundary exponent sum 127, rounds up to FLT_MIN", 0x00FFFFFF, 0x3F000001, 309},
    };
    for (const Case& c : cases) {
        const Rig::Call r = rig.call(c.a, c.b);
        EXPECT_EQ(r.bits, reference(c.a, c.b)) << c.path;
        EXPECT_EQ(r.cycles, c.clocks) << c.path;
    }
}

// One call per path through asm/fsmulf.asm: the exact count pins the path's cost; each
// case also checks that it takes the path it names.
TEST(FsmulTiming, FaithfulClocksPerPath) {
    Rig rig(build_of(Impl::AsmFaithful));
    auto top = [](uint32_t x) { return ((x & kMantissa) | kHidden) >> 16; };
    struct Case {
        const char* path;
        uint32_t a, b, clocks;
        int kind;  // 1: a2*b2 >= 0x8000, 0: below, -1: not a product path
    } cases[] = {
        {"a2*b2 >= 0x8000, exponent sum < 256 (1.5 x 1.5)", 0x3FC00000, 0x3FC00000, 170, 1},
        {"a2*b2 >= 0x8000, random mantissas", 0xB76F326C, 0xC6910FAF, 170, 1},
        {"a2*b2 >= 0x8000, exponent sum >= 256 (3 x 3)", 0x40400000, 0x40400000, 175, 1},
        {"a2*b2 < 0x8000, sum below 2^31 (1 x 1)", 0x3F800000, 0x3F800000, 197, 0},
        {"a2*b2 < 0x8000, sum below 2^31, random mantissas", 0x3F912345, 0x3F8ABCDE, 197, 0},
        {"a2*b2 < 0x8000, exponent sum >= 256 (1 x 2^8)", 0x3F800000, 0x43800000, 198, 0},
        {"a2*b2 < 0x8000, sum 2^31 or more", 0x3FB5FFFF, 0x3FB5FFFF, 203, 0},
        {"a = -0", 0x80000000, 0x40400000, 33, -1},
        {"b = -0", 0x40400000, 0x80000000, 55, -1},
        {"overflow: FLT_MAX x 2", 0x7F7FFFFF, 0x40000000, 81, -1},
        {"boundary exponent sum 381: FLT_MAX x 1", 0x7F7FFFFF, 0x3F800000, 256, -1},
    };
    for (const Case& c : cases) {
        const Rig::Call r = rig.call(c.a, c.b);
        EXPECT_EQ(r.bits, reference_faithful(c.a, c.b)) << c.path;
        EXPECT_EQ(r.cycles, c.clocks) << c.path;
        if (c.kind >= 0) {
            EXPECT_EQ(top(c.a) * top(c.b) >= 0x8000, c.kind == 1) << c.path;
        }
    }
    const uint64_t s = static_cast<uint64_t>(top(0x3FB5FFFF)) * top(0x3FB5FFFF);
    EXPECT_LT(s, 0x8000u);
}

// The faithful routine against the correctly rounded one on the timing set: faster, and
// its results differ from the correctly rounded product on some calls, never by a unit
// beyond the bracketing pair.
TEST(FsmulTiming, FaithfulAgainstCorrectlyRounded) {
    const std::vector<Pair> pairs = typical_pairs(50000, 4);
    Rig f_rig(build_of(Impl::AsmFaithful)), a_rig(build_of(Impl::Asm));
    Stats fs, as;
    size_t differ = 0;
    for (const auto& p : pairs) {
        const Rig::Call f = f_rig.call(p.a, p.b), a = a_rig.call(p.a, p.b);
        ASSERT_EQ(f.bits, reference_faithful(p.a, p.b));
        ASSERT_TRUE(is_faithful(p.a, p.b, f.bits));
        differ += f.bits != a.bits;
        fs.add(f.cycles);
        as.add(a.cycles);
    }
    report(to_string(Impl::AsmFaithful), "timing set", fs);
    EXPECT_LE(fs.mean(), 182.4);
    EXPECT_LE(fs.max, 211u);
    EXPECT_LT(fs.mean(), as.mean() - 10.0);
    EXPECT_GT(differ, pairs.size() / 10);
}

// One call per path through firmware/float/fsmul.c as SDCC compiles it (the same cases
// as the asm's), and its mean on the timing set: the clocks the C costs today.
TEST(FsmulTiming, CClocksPerPath) {
    Rig rig(build_of(Impl::C));
    struct Case {
        const char* path;
        uint32_t a, b, clocks;
    } cases[] = {
        {"pi x e", 0x40490FDB, 0x402DF854, 333u},
        {"normalised, round down", 0xB915FB04, 0x46662406, 333u},
        {"normalised, round up", 0xB76F326C, 0xC6910FAF, 336u},
        {"not normalised, round down (1 x 1)", 0x3F800000, 0x3F800000, 354u},
        {"not normalised, round up", 0x440EAF66, 0xB8A92A29, 377u},
        {"normalised, rounding bits near half: exact low part", 0xB46A0266, 0xC8126141, 447u},
        {"exact tie, 4097 x 4097 = 2^24 + 2^13 + 1", 0x45800800, 0x45800800, 522u},
        {"a = -0", 0x80000000, 0x40400000, 99u},
        {"b = -0", 0x40400000, 0x80000000, 111u},
        {"overflow: FLT_MAX x 2", 0x7F7FFFFF, 0x40000000, 412u},
        {"boundary exponent sum 381: FLT_MAX x 1", 0x7F7FFFFF, 0x3F800000, 387u},
        {"boundary exponent sum 127, rounds up to FLT_MIN", 0x00FFFFFF, 0x3F000001, 451u},
    };
    for (const Case& c : cases) {
        const Rig::Call r = rig.call(c.a, c.b);
        EXPECT_EQ(r.bits, reference(c.a, c.b)) << c.path;
        EXPECT_EQ(r.cycles, c.clocks) << c.path;
    }
    Stats st;
    for (const auto& p : typical_pairs(50000, 4)) st.add(rig.call(p.a, p.b).cycles);
    report(to_string(Impl::C), "timing set", st);
    EXPECT_LE(st.mean(), 354.4);
    EXPECT_LE(st.max, 534u);
}

// The paper's hand-optimised multiply was 35 % faster than its C library (270 -> 175
// clocks). On the same operands the asm is at least 33 % faster than SDCC 4.2's library
// routine (300 clocks here), and correctly rounded where the library is not.
TEST(FsmulTiming, AsmAgainstTheSdccLibrary) {
    const std::vector<Pair> pairs = typical_pairs(50000, 4);
    Rig asm_rig(build_of(Impl::Asm)), lib_rig(build_of(Impl::SdccLibrary));
    Stats as, ls;
    size_t lib_inexact = 0;
    for (const auto& p : pairs) {
        const Rig::Call a = asm_rig.call(p.a, p.b), l = lib_rig.call(p.a, p.b);
        ASSERT_EQ(a.bits, reference(p.a, p.b));
        lib_inexact += l.bits != reference(p.a, p.b);
        as.add(a.cycles);
        ls.add(l.cycles);
    }
    report(to_string(Impl::Asm), "timing set", as);
    report(to_string(Impl::SdccLibrary), "timing set", ls);
    EXPECT_LE(as.mean(), 196.5);
    EXPECT_LE(as.max, 290u);
    EXPECT_LE(as.mean(), 0.67 * ls.mean());
    EXPECT_GT(lib_inexact, 0u) << "SDCC's routine is expected to round some products differently";
    // The library also returns +0 for -0 x 3 and overflows FLT_MAX x 1.
    EXPECT_EQ(lib_rig.call(0x80000000, 0x40400000).bits, 0x00000000u);
    EXPECT_EQ(lib_rig.call(0x7F7FFFFF, 0x3F800000).bits, 0x7F800000u);
}

// The project's object is linked before the SDCC libraries: its ___fsmul is the one the
// image uses, and the library's _fsmul module is not linked at all.
TEST(FsmulLink, ProjectFsmulReplacesTheLibrary) {
    for (Impl impl : {Impl::Asm, Impl::C}) {
        const Build& b = build_of(impl);
        ASSERT_TRUE(b.syms.count("___fsmul"));
        EXPECT_EQ(b.syms.at("___fsmul").module, "fsmul") << to_string(impl);
    }
    const Build& lib = build_of(Impl::SdccLibrary);
    EXPECT_EQ(lib.syms.at("___fsmul").module, "_fsmul");
    const Build& faithful = build_of(Impl::AsmFaithful);
    EXPECT_EQ(faithful.syms.at("___fsmul").module, "fsmulf");
}

// ---- the C implementation on the host (the same source, host compiler)

TEST(FsmulHost, CMatchesTheModel) {
    std::vector<Pair> all = uniform_pairs(1000000, 21);
    for (const auto& p : typical_pairs(1000000, 22)) all.push_back(p);
    for (const auto& p : edge_pairs()) all.push_back(p);
    int failures = 0;
    for (const auto& p : all) {
        const uint32_t got = bits_of(fsmul_c(float_of(p.a), float_of(p.b))), want = reference(p.a, p.b);
        if (got != want) {
            ADD_FAILURE() << hex(p.a) << " * " << hex(p.b) << " = " << hex(got) << ", expected " << hex(want);
            if (++failures >= 10) break;
        }
    }
}

}  // namespace
}  // namespace iss::fsmul
