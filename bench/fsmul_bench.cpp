// Float-multiply benchmark: SYSCLK clocks per ___fsmul call (LCALL and RET included) on
// the simulated C8051F411 for the hand-written asm/fsmul.asm, the C
// firmware/float/fsmul.c and SDCC 4.2's library routine, next to the paper's figures
// (SS-411 algorithm enhancements, Table 3: C library 270, hand-optimised 175).
//
//   fsmul_bench [--pairs N] [--seed S] [--source-dir DIR] [--asm FILE] [--faithful FILE] [--c FILE]
//
// The representative operand set is the one of the SS-411 algorithms' data: random
// mantissas and signs, both exponents within 2^+-24 of 1. The report also gives
// uniform random normal operands and products with a zero operand.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "firmware/fsmul_rig.h"

namespace {

using namespace iss::fsmul;

struct Result {
    double mean = 0;
    uint32_t min = UINT32_MAX, max = 0;
    size_t inexact = 0;     // results that differ from the correctly rounded product
    size_t off_model = 0;   // results that differ from the routine's own model
};

Result measure(Rig& rig, Impl impl, const std::vector<std::pair<uint32_t, uint32_t>>& pairs) {
    Result r;
    uint64_t sum = 0;
    for (const auto& [a, b] : pairs) {
        const Rig::Call c = rig.call(a, b);
        sum += c.cycles;
        r.min = std::min(r.min, c.cycles);
        r.max = std::max(r.max, c.cycles);
        if (c.bits != reference(a, b)) ++r.inexact;
        if (impl == Impl::AsmFaithful && c.bits != reference_faithful(a, b)) ++r.off_model;
    }
    r.mean = pairs.empty() ? 0.0 : static_cast<double>(sum) / static_cast<double>(pairs.size());
    return r;
}

int usage() {
    std::fprintf(stderr, "usage: fsmul_bench [--pairs N] [--seed S] [--source-dir DIR] [--asm FILE] [--faithful FILE] [--c FILE]\n");
    return 2;
}

}  // namespace

int main(int argc, char** argv) {
    size_t n = 200000;
    uint64_t seed = 1;
    std::string source_dir = ISS_SOURCE_DIR, asm_file, faithful_file, c_file;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (i + 1 >= argc) return usage();
        const char* v = argv[++i];
        if (arg == "--pairs") n = std::strtoull(v, nullptr, 0);
        else if (arg == "--seed") seed = std::strtoull(v, nullptr, 0);
        else if (arg == "--source-dir") source_dir = v;
        else if (arg == "--asm") asm_file = v;
        else if (arg == "--faithful") faithful_file = v;
        else if (arg == "--c") c_file = v;
        else return usage();
    }

    Operands g(seed);
    std::vector<std::pair<uint32_t, uint32_t>> typical(n), uniform(n), zeros(n / 10 + 1);
    for (auto& p : typical) p = g.typical_pair();
    for (auto& p : uniform) p = g.uniform_pair();
    for (auto& p : zeros) {
        p = g.typical_pair();
        ((g.bits() & 1) ? p.first : p.second) &= kSign;  // +-0
    }

    struct Row {
        Impl impl;
        Result typical, uniform, zeros;
    };
    std::vector<Row> rows;
    for (Impl impl : {Impl::SdccLibrary, Impl::C, Impl::Asm, Impl::AsmFaithful}) {
        const std::string& override = impl == Impl::Asm           ? asm_file
                                      : impl == Impl::AsmFaithful ? faithful_file
                                      : impl == Impl::C           ? c_file
                                                                  : std::string();
        Rig rig(build(impl, source_dir, override));
        rows.push_back({impl, measure(rig, impl, typical), measure(rig, impl, uniform), measure(rig, impl, zeros)});
    }

    std::printf("SYSCLK clocks per float multiply on the simulated C8051F411 (CIP-51 timing),\n"
                "LCALL and RET included; %zu operand pairs per set (seed %llu)\n\n",
                n, static_cast<unsigned long long>(seed));
    std::printf("%-28s %8s %6s %6s %10s %8s %8s %8s\n", "implementation", "mean", "min", "max", "uniform", "x0",
                "inexact", "off-model");
    std::printf("%-28s %8d %6s %6s %10s %8s %8s %8s\n", "paper: C library", 270, "", "", "", "", "", "");
    std::printf("%-28s %8d %6s %6s %10s %8s %8s %8s\n", "paper: hand-optimised", 175, "", "", "", "", "", "");
    for (const Row& r : rows)
        std::printf("%-28s %8.1f %6u %6u %10.1f %8.1f %8zu %8zu\n", to_string(r.impl), r.typical.mean, r.typical.min,
                    r.typical.max, r.uniform.mean, r.zeros.mean, r.typical.inexact + r.uniform.inexact,
                    r.typical.off_model + r.uniform.off_model);
    const double lib = rows[0].typical.mean, c = rows[1].typical.mean, a = rows[2].typical.mean,
                 f = rows[3].typical.mean;
    std::printf("\nmean: operands within 2^+-24 (the algorithms' data); uniform: uniform random normal\n"
                "operands; x0: one operand +-0; inexact: results (of both sets) that differ from the\n"
                "correctly rounded product; off-model: results of the faithful routine that differ from\n"
                "its bit-exact model (reference_faithful, tests/firmware/fsmul_rig.h).\n\n");
    // The paper's Table 3 per call: each C routine against each hand-written one; the
    // overall (per measurement) columns need the firmware: scripts/main.sh prints them.
    std::printf("Table 3 per call, speed-up as the paper's (old - new) / old:\n");
    std::printf("  %-26s %9s %-26s %11s %18s\n", "C routine", "C clocks", "asm routine", "asm clocks",
                "multiply speed-up");
    std::printf("  %-26s %9d %-26s %11d %17.1f %%\n", "paper: C library", 270, "paper: hand-optimised", 175,
                100.0 * (270.0 - 175.0) / 270.0);
    for (size_t ci = 0; ci < 2; ++ci)
        for (size_t ai = 2; ai < 4; ++ai) {
            const double cc = rows[ci].typical.mean, ac = rows[ai].typical.mean;
            std::printf("  %-26s %9.1f %-26s %11.1f %17.1f %%\n", to_string(rows[ci].impl), cc,
                        to_string(rows[ai].impl), ac, 100.0 * (cc - ac) / cc);
        }
    std::printf("  against the paper's 175: asm/fsmul.asm %+.1f, asm/fsmulf.asm %+.1f clocks; the\n"
                "  per-measurement (overall) speed-up is in scripts/main.sh (the firmware images on the\n"
                "  simulated board)\n",
                a - 175.0, f - 175.0);
    (void)lib;
    (void)c;
    return 0;
}
