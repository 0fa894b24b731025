// The float-multiply rig shared by tests/firmware/fsmul_test.cpp and
// bench/fsmul_bench.cpp: builds a firmware-like SDCC program around one implementation
// of ___fsmul (the hand-written asm/fsmul.asm or its faithfully rounded asm/fsmulf.asm,
// the C firmware/float/fsmul.c, or SDCC's own library routine), runs it on the simulated C8051F411 and calls ___fsmul exactly
// as SDCC-compiled code does, measuring the SYSCLK cycles of every call. Also the
// reference models of the implementations' contracts, and operand generators.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "io/image_loader.h"
#include "f41x/machine.h"

namespace iss::fsmul {

enum class Impl { Asm, AsmFaithful, C, SdccLibrary };

inline const char* to_string(Impl i) {
    switch (i) {
    case Impl::Asm: return "asm/fsmul.asm";
    case Impl::AsmFaithful: return "asm/fsmulf.asm (faithful)";
    case Impl::C: return "firmware/float/fsmul.c";
    case Impl::SdccLibrary: return "SDCC 4.2 library";
    }
    return "?";
}

// The firmware's SDCC options (firmware/CMakeLists.txt): medium model, F411 memory sizes.
inline constexpr const char* kSdccFlags =
    "-mmcs51 --model-medium --std-c11 --opt-code-speed --code-size 0x7E00 --iram-size 256 --xram-size 2048";

// Pairs per in-situ batch: 12 bytes each in the 2 KiB XRAM.
inline constexpr unsigned kBatchPairs = 160;

// The harness: the startup turns the PCA watchdog off (as the firmware must), main()
// multiplies batches of pairs in XRAM with ordinary SDCC-compiled code, and probe()
// is a bare LCALL ___fsmul for exact per-call measurements.
inline constexpr const char* kHarnessSource = R"(
#define N_PAIRS 160
__sfr __at(0xD9) PCA0MD;
unsigned char _sdcc_external_startup(void)
{
    PCA0MD &= ~0x40; /* WDTE = 0 */
    return 0;
}
__xdata float xa[N_PAIRS], xb[N_PAIRS], xr[N_PAIRS];
__xdata volatile unsigned char n_pairs;
void harness_idle(void) { }
void probe(void) __naked
{
    __asm
    lcall ___fsmul
probe_stop$:
    sjmp probe_stop$
    __endasm;
}
void main(void)
{
    unsigned char i;
    for (;;) {
        harness_idle();
        for (i = 0; i < n_pairs; i++)
            xr[i] = xa[i] * xb[i];
    }
}
)";

struct Symbol {
    uint32_t addr;
    std::string module;
};

struct Build {
    Impl impl;
    Image image;
    std::map<std::string, Symbol> syms;
    uint32_t sym(const std::string& name) const {
        auto it = syms.find(name);
        if (it == syms.end()) throw std::runtime_error("fsmul rig: no symbol " + name);
        return it->second.addr;
    }
};

namespace detail {

inline std::string slurp(const std::filesystem::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

inline void sh(const std::string& cmd, const std::filesystem::path& log) {
    if (std::system((cmd + " >" + log.string() + " 2>&1").c_str()) != 0)
        throw std::runtime_error("fsmul rig: command failed: " + cmd + "\n" + slurp(log));
}

}  // namespace detail

// Builds the harness with `impl`: the implementation's object is linked before the SDCC
// libraries, so the linker takes its ___fsmul and never pulls the library's _fsmul.
// `override_source` replaces the implementation's source file (for experiments).
inline Build build(Impl impl, const std::string& source_dir, const std::string& override_source = "") {
    namespace fs = std::filesystem;
    static int counter = 0;
    const fs::path d = fs::temp_directory_path() /
                       ("iss8051_fsmul_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::create_directories(d);
    std::ofstream(d / "harness.c") << kHarnessSource;
    const std::string cd = "cd " + d.string() + " && ";
    const std::string flags = kSdccFlags;
    std::string objs = "harness.rel";
    detail::sh(cd + "sdcc " + flags + " -c harness.c", d / "cc.log");
    if (impl == Impl::Asm || impl == Impl::AsmFaithful) {
        const std::string def = impl == Impl::Asm ? "/asm/fsmul.asm" : "/asm/fsmulf.asm";
        const std::string src = override_source.empty() ? source_dir + def : override_source;
        detail::sh(cd + "sdas8051 -plosgff -o fsmul.rel " + src, d / "as.log");
        objs += " fsmul.rel";
    } else if (impl == Impl::C) {
        const std::string src = override_source.empty() ? source_dir + "/firmware/float/fsmul.c" : override_source;
        detail::sh(cd + "sdcc " + flags + " $(grep -v '^#' " + source_dir + "/firmware/float/fsmul.flags) -c -o fsmul.rel " + src, d / "cc2.log");
        objs += " fsmul.rel";
    }
    detail::sh(cd + "sdcc " + flags + " -o harness.ihx " + objs, d / "ld.log");
    Build b{impl, load_intel_hex((d / "harness.ihx").string(), 0x10000), {}};
    // Map lines: "C:   000000FB  ___fsmul    fsmul" (area letter, address, name, module).
    const std::regex line(R"(^\s*(?:[A-Z]:)?\s+([0-9A-Fa-f]{8})\s+(\S+)\s+(\S+)\s*$)");
    std::istringstream map(detail::slurp(d / "harness.map"));
    for (std::string l; std::getline(map, l);) {
        std::smatch mt;
        if (std::regex_match(l, mt, line))
            b.syms[mt[2]] = Symbol{static_cast<uint32_t>(std::stoul(mt[1], nullptr, 16)), mt[3]};
    }
    fs::remove_all(d);
    return b;
}

// SFR addresses of the registers SDCC passes a float in (and the stack pointer).
inline constexpr uint8_t kSp = 0x81, kDpl = 0x82, kDph = 0x83, kB = 0xF0;
inline constexpr uint8_t kPswBankBits = 0x18;  // RS1:RS0

// A simulated C8051F411 running the harness, stopped in harness_idle() after the
// startup; call() runs one ___fsmul with SDCC's calling convention.
class Rig {
public:
    // Where the probe's stack frame sits: the second argument at kFrame+1..kFrame+4.
    static constexpr uint8_t kFrame = 0xC0;

    explicit Rig(const Build& b) : m_(DeviceKind::C8051F411) {
        m_.cpu().load_code(b.image.bytes);
        idle_ = static_cast<uint16_t>(b.sym("_harness_idle"));
        probe_ = static_cast<uint16_t>(b.sym("_probe"));
        xa_ = static_cast<uint16_t>(b.sym("_xa"));
        xb_ = static_cast<uint16_t>(b.sym("_xb"));
        xr_ = static_cast<uint16_t>(b.sym("_xr"));
        n_ = static_cast<uint16_t>(b.sym("_n_pairs"));
        if (run_to(idle_, 5'000'000) != StopReason::StopAddress)
            throw std::runtime_error("fsmul rig: the harness did not reach harness_idle()");
    }

    Machine& machine() { return m_; }
    const Machine& machine() const { return m_; }

    struct Call {
        uint32_t bits;    // the result, A:B:DPH:DPL
        uint32_t cycles;  // SYSCLK cycles from the LCALL to the return, both included
        bool frame_ok;    // SP back at the caller's value, register bank unchanged
    };

    // First argument in DPL (LSB), DPH, B, A (MSB); the second pushed LSB first, so that
    // SP-2..SP-5 at entry hold its bytes 3..0; the result in DPL, DPH, B, A.
    Call call(uint32_t a, uint32_t b) {
        Cpu& c = m_.cpu();
        auto iram = c.iram();
        for (unsigned i = 0; i < 4; ++i) iram[kFrame + 1 + i] = static_cast<uint8_t>(b >> (8 * i));
        c.write_direct(kSp, kFrame + 4);
        c.write_direct(kDpl, static_cast<uint8_t>(a));
        c.write_direct(kDph, static_cast<uint8_t>(a >> 8));
        c.write_direct(kB, static_cast<uint8_t>(a >> 16));
        c.set_a(static_cast<uint8_t>(a >> 24));
        c.set_psw(0);
        c.set_pc(probe_);
        const Cycles t0 = c.now();
        if (run_to(static_cast<uint16_t>(probe_ + 3), 100'000) != StopReason::StopAddress)
            throw std::runtime_error("fsmul rig: ___fsmul did not return");
        Call r;
        r.cycles = static_cast<uint32_t>((c.now() - t0).n);
        r.bits = static_cast<uint32_t>(c.a()) << 24 | static_cast<uint32_t>(c.b()) << 16 |
                 static_cast<uint32_t>(c.read_direct(kDph)) << 8 | c.read_direct(kDpl);
        r.frame_ok = c.sp() == kFrame + 4 && (c.psw() & kPswBankBits) == 0;
        return r;
    }

    // One batch through the harness's C loop (xr[i] = xa[i] * xb[i]).
    void batch(const uint32_t* a, const uint32_t* b, uint32_t* r, unsigned n) {
        Cpu& c = m_.cpu();
        auto x = c.xram();
        auto put = [&](uint16_t at, uint32_t v) {
            for (unsigned i = 0; i < 4; ++i) x[at + i] = static_cast<uint8_t>(v >> (8 * i));
        };
        for (unsigned i = 0; i < n; ++i) {
            put(static_cast<uint16_t>(xa_ + 4 * i), a[i]);
            put(static_cast<uint16_t>(xb_ + 4 * i), b[i]);
        }
        x[n_] = static_cast<uint8_t>(n);
        c.set_pc(idle_);
        c.step();  // leave harness_idle()'s first instruction
        if (run_to(idle_, 2'000'000ull * n + 100'000) != StopReason::StopAddress)
            throw std::runtime_error("fsmul rig: the batch did not finish");
        for (unsigned i = 0; i < n; ++i) {
            uint32_t v = 0;
            for (unsigned k = 0; k < 4; ++k) v |= static_cast<uint32_t>(x[xr_ + 4 * i + k]) << (8 * k);
            r[i] = v;
        }
    }

private:
    StopReason run_to(uint16_t addr, uint64_t max_cycles) {
        Cpu::Limits l;
        l.stop_at = addr;
        l.max_cycles = m_.cpu().now() + Cycles{max_cycles};
        return m_.cpu().run(l);
    }

    Machine m_;
    uint16_t idle_ = 0, probe_ = 0, xa_ = 0, xb_ = 0, xr_ = 0, n_ = 0;
};

// ---- the contract, as a model

inline uint32_t bits_of(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}
inline float float_of(uint32_t u) {
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

inline constexpr uint32_t kSign = 0x80000000u;
inline constexpr uint32_t kInf = 0x7F800000u;
inline constexpr uint32_t kMantissa = 0x7FFFFFu;
inline constexpr uint32_t kHidden = 0x800000u;
inline constexpr int kBias = 127;

inline int exponent_of(uint32_t u) { return static_cast<int>((u >> 23) & 0xFF); }

// What both implementations return: a zero exponent field is a (signed) zero; any other
// exponent field, 255 included, is taken at face value as 1.m x 2^(e-127); the product
// is rounded to 24 bits (nearest, ties to even) with an unbounded exponent, then a
// result below 2^-126 becomes a signed zero and one of 2^128 or more a signed infinity.
inline uint32_t reference(uint32_t a, uint32_t b) {
    const uint32_t sign = (a ^ b) & kSign;
    const int ea = exponent_of(a), eb = exponent_of(b);
    if (ea == 0 || eb == 0) return sign;
    const uint64_t p = static_cast<uint64_t>((a & kMantissa) | kHidden) * ((b & kMantissa) | kHidden);
    int e = ea + eb - kBias;
    const int shift = (p >> 47) ? 24 : 23;
    if (shift == 24) ++e;
    uint64_t m = p >> shift;
    const uint64_t rem = p & ((uint64_t{1} << shift) - 1), half = uint64_t{1} << (shift - 1);
    if (rem > half || (rem == half && (m & 1))) {
        if (++m >> 24) {
            m >>= 1;
            ++e;
        }
    }
    if (e <= 0) return sign;
    if (e >= 255) return sign | kInf;
    return sign | static_cast<uint32_t>(e) << 23 | (static_cast<uint32_t>(m) & kMantissa);
}

// The faithfully rounded asm/fsmulf.asm, bit by bit: a2*b2 >= 0x8000 takes the sum S of
// the seven byte products of weight 2^16 and up (a0*b1 by its high byte only) plus 0xFF,
// in units of 2^16, and truncates it to S >> 8; otherwise S also gets the high byte of
// a1*b0, the constant is 2, and S is truncated to S >> 8 or S >> 7 as S >= 2^31 or not.
// Zeros, the exponent range and garbage operands as reference().
inline uint32_t reference_faithful(uint32_t a, uint32_t b) {
    const uint32_t sign = (a ^ b) & kSign;
    const int ea = exponent_of(a), eb = exponent_of(b);
    if (ea == 0 || eb == 0) return sign;
    const uint32_t ma = (a & kMantissa) | kHidden, mb = (b & kMantissa) | kHidden;
    auto byte = [](uint32_t m, int i) { return (m >> (8 * i)) & 0xFFu; };
    auto p = [&](int i, int j) { return byte(ma, i) * byte(mb, j); };
    uint64_t s = (static_cast<uint64_t>(p(2, 2)) << 16) + (static_cast<uint64_t>(p(1, 2) + p(2, 1)) << 8) + p(0, 2) +
                 p(2, 0) + p(1, 1) + (p(0, 1) >> 8);
    int e = ea + eb - kBias;
    uint64_t m;
    if (p(2, 2) >= 0x8000) {
        m = (s + 0xFF) >> 8;
        ++e;
    } else {
        s += (p(1, 0) >> 8) + 2;
        if (s >> 31) {
            m = s >> 8;
            ++e;
        } else {
            m = s >> 7;
        }
    }
    if (e <= 0) return sign;
    if (e >= 255) return sign | kInf;
    return sign | static_cast<uint32_t>(e) << 23 | (static_cast<uint32_t>(m) & kMantissa);
}

// Whether r is a faithful rounding of a x b under the contract: one of the two 24-bit
// values that bracket the exact product (the product itself if it has 24 bits), with
// the exponent unbounded, then below 2^-126 a signed zero and from 2^128 a signed
// infinity; zeros and garbage operands as reference().
inline bool is_faithful(uint32_t a, uint32_t b, uint32_t r) {
    const uint32_t sign = (a ^ b) & kSign;
    const int ea = exponent_of(a), eb = exponent_of(b);
    if (ea == 0 || eb == 0) return r == sign;
    const uint64_t p = static_cast<uint64_t>((a & kMantissa) | kHidden) * ((b & kMantissa) | kHidden);
    int e = ea + eb - kBias;
    const int shift = (p >> 47) ? 24 : 23;
    if (shift == 24) ++e;
    const uint64_t lo = p >> shift;
    const bool exact = (p & ((uint64_t{1} << shift) - 1)) == 0;
    auto pack = [&](uint64_t m, int ex) -> uint32_t {
        if (m >> 24) {
            m >>= 1;
            ++ex;
        }
        if (ex <= 0) return sign;
        if (ex >= 255) return sign | kInf;
        return sign | static_cast<uint32_t>(ex) << 23 | (static_cast<uint32_t>(m) & kMantissa);
    };
    return r == pack(lo, e) || (!exact && r == pack(lo + 1, e));
}

// The model an implementation is checked against, bit by bit.
inline uint32_t model(Impl impl, uint32_t a, uint32_t b) {
    return impl == Impl::AsmFaithful ? reference_faithful(a, b) : reference(a, b);
}

// ---- operands

class Operands {
public:
    explicit Operands(uint64_t seed) : rng_(seed) {}
    uint32_t bits() { return static_cast<uint32_t>(rng_()); }
    // A normal number with its biased exponent in [lo, hi], random mantissa and sign.
    uint32_t normal(int lo, int hi) {
        const uint32_t e = static_cast<uint32_t>(lo + static_cast<int>(rng_() % static_cast<uint64_t>(hi - lo + 1)));
        return (bits() & (kSign | kMantissa)) | e << 23;
    }
    // Uniform random bit patterns of normal numbers whose product is normal.
    std::pair<uint32_t, uint32_t> uniform_pair() {
        for (;;) {
            const uint32_t a = bits(), b = bits();
            const int ea = exponent_of(a), eb = exponent_of(b);
            if (ea == 0 || ea == 255 || eb == 0 || eb == 255) continue;
            const uint32_t r = reference(a, b);
            if (exponent_of(r) != 0 && exponent_of(r) != 255) return {a, b};
        }
    }
    // Magnitudes of the SS-411 algorithms' data (pixel sums, angles, Jacobian entries,
    // normal-equation terms): both exponents within 2^+-24 of 1.
    std::pair<uint32_t, uint32_t> typical_pair() { return {normal(kBias - 24, kBias + 24), normal(kBias - 24, kBias + 24)}; }
    std::mt19937_64& rng() { return rng_; }

private:
    std::mt19937_64 rng_;
};

}  // namespace iss::fsmul
