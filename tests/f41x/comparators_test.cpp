// Comparators CP0/CP1 (DS §9, f41x_blocks.md §3): the output after the power-up time and
// the mode's response time to the cycle, the hysteresis bands, CPnRIF/CPnFIF on their
// edges only, the false-edge flags after enable and mode changes, the interrupts at 0x63
// and 0x6B, the crossbar outputs, and comparator 0 as a reset source (RSTSRC.C0RSEF).
//
// All programs run at 24.5 MHz (OSCICN = 0x87) with a sled of 1-cycle NOPs, so that every
// cycle is an instruction boundary. Cycle counts at 24.5 MHz (DS Table 9.1, rounded up):
//   power-up 2.3 us = 57 cycles
//   mode 0: rising 120 ns = 3, falling 160 ns = 4
//   mode 1: rising 200 ns = 5, falling 340 ns = 9
//   mode 2: rising 360 ns = 9, falling 720 ns = 18
//   mode 3: rising 2.2 us = 54, falling 7.2 us = 177
// The sampling period is the rising response time of the mode.
#include <gtest/gtest.h>

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "asm.h"
#include "f41x/comparators.h"
#include "f41x/ports.h"

namespace iss::test {
namespace {

constexpr uint8_t CPT1CN = 0x9A, CPT0CN = 0x9B, CPT1MD = 0x9C, CPT0MD = 0x9D, CPT1MX = 0x9E, CPT0MX = 0x9F;
constexpr uint8_t RSTSRC = 0xEF;
constexpr uint8_t CPEN = 0x80, CPOUT = 0x40, RIF = 0x20, FIF = 0x10;
constexpr uint16_t kStartAddr = 0x0100, kAfterStart = 0x0103;  // the enable is a 3-byte MOV
constexpr uint64_t kPowerUp = 57;
constexpr uint64_t kRise[4] = {3, 5, 9, 54};
constexpr uint64_t kFall[4] = {4, 9, 18, 177};

// Pin voltages as steps in time: each pin has a list of (from cycle, volts).
struct TestBoard : Board {
    struct Step {
        uint64_t from;
        double volts;
    };
    std::vector<Step> pins[3][8];
    struct Output {
        PinRef pin;
        bool level;
        Cycles at;
    };
    std::vector<Output> outputs;
    void set(unsigned port, unsigned pin, uint64_t from, double v) { pins[port][pin].push_back({from, v}); }
    double analog_voltage(unsigned port, unsigned pin, Cycles at) override {
        double v = 0;
        for (const auto& s : pins[port][pin])
            if (at.n >= s.from) v = s.volts;
        return v;
    }
    void pin_output(unsigned port, unsigned pin, bool level, Cycles at) override {
        outputs.push_back({PinRef{static_cast<uint8_t>(port), static_cast<uint8_t>(pin)}, level, at});
    }
};

struct Program {
    std::string setup;                       // after the common init
    std::string start = "mov 0x9B,#0x80";    // CPT0CN = CP0EN, at kStartAddr
    std::string isr0 = "inc 0x40\n mov 0x41,0x9B\n anl 0x9B,#0xCF\n reti";
    std::string isr1 = "inc 0x42\n mov 0x43,0x9A\n anl 0x9A,#0xCF\n reti";
    std::string text() const {
        std::string nops;
        for (int i = 0; i < 3000; ++i) nops += " nop\n";
        return fmt::format(R"(
        .org 0x0000
            ljmp init
        .org 0x0063
            ljmp isr0
        .org 0x006B
            ljmp isr1
        .org 0x0080
        init:
            mov 0x30,0xEF       ; RSTSRC as the program starts
            mov a,0x30
            jb acc.5,halt       ; after a comparator 0 reset: stop
            anl 0xD9,#0xBF      ; watchdog off
            mov 0xB2,#0x87      ; OSCICN: 24.5 MHz
            mov 0xF1,#0xF0      ; P0MDIN: P0.0-P0.3 analog
            mov 0x9F,#0x00      ; CPT0MX: CP0+ = P0.0, CP0- = P0.1
            mov 0x9E,#0x11      ; CPT1MX: CP1+ = P0.2, CP1- = P0.3
            {}
            ljmp 0x0100
        isr0:
            {}
        isr1:
            {}
        halt: sjmp halt
        .org 0x0100
            {}
            {}
        here: sjmp here
        )", setup, isr0, isr1, start, nops);
    }
};

struct Bench {
    explicit Bench(const Program& p) : b(assemble(p.text())) { b.m.set_board(&board); }
    Cpu& cpu() { return b.m.cpu(); }
    Comparators& cmp() { return *b.m.find<Comparators>(); }
    uint8_t rd(uint8_t a) { return cpu().read_direct(a); }
    // Runs to just after the enabling instruction; returns its end.
    Cycles run_to_start() {
        EXPECT_EQ(b.run_to(kAfterStart, 1'000'000), StopReason::StopAddress);
        return cpu().now();
    }
    // Steps until (SFR `addr` & mask) == want; returns that cycle (kNever after `limit`).
    Cycles step_until(uint8_t addr, uint8_t mask, uint8_t want, uint64_t limit = 2000) {
        for (uint64_t i = 0; i < limit; ++i) {
            if ((rd(addr) & mask) == want) return cpu().now();
            cpu().step();
        }
        return kNever;
    }
    void step_to(Cycles t) {
        while (cpu().now() < t) cpu().step();
    }
    TestBoard board;
    MachineBench b;
};

// CPnOUT reads 0 and no flag is set until the power-up time has passed; then the output is
// the comparison and both flags are set (the false edges, DS p.85).
TEST(Comparators, PowerUpHoldsTheOutputLowThenSetsBothFalseEdgeFlags) {
    for (bool high : {true, false}) {
        Bench t{Program{}};
        t.board.set(0, 0, 0, high ? 1.2 : 0.8);
        t.board.set(0, 1, 0, 1.0);
        const Cycles t0 = t.run_to_start();
        EXPECT_EQ(t.cmp().power_up_cycles(), Cycles{kPowerUp});
        t.step_to(t0 + Cycles{kPowerUp - 1});
        EXPECT_EQ(t.rd(CPT0CN), CPEN) << "still powering up";
        t.cpu().step();
        ASSERT_EQ(t.cpu().now(), t0 + Cycles{kPowerUp});
        EXPECT_EQ(t.rd(CPT0CN), CPEN | RIF | FIF | (high ? CPOUT : 0));
    }
}

// Reset values (DS Table 11.2 / SFR Def 9.1-9.6) and the unused CPTnMD bits.
TEST(Comparators, ResetValuesAndWritableBits) {
    Program p;
    p.setup = "mov 0x9C,#0xFF\n mov 0x9A,#0x40";  // CPT1MD all ones; CPT1CN: write the read-only CP1OUT
    Bench t{p};
    EXPECT_EQ(t.rd(CPT0CN), 0x00);
    EXPECT_EQ(t.rd(CPT0MD), 0x02);
    EXPECT_EQ(t.rd(CPT1MX), 0xFF);
    t.run_to_start();
    EXPECT_EQ(t.rd(CPT1MD), 0x33) << "bits 7, 6, 3, 2 read 0";
    EXPECT_EQ(t.rd(CPT1CN), 0x00) << "CP1OUT is read-only, 0 while disabled";
    EXPECT_EQ(t.rd(CPT0MX), 0x00);
    EXPECT_EQ(t.rd(CPT1MX), 0x11);
    EXPECT_TRUE(t.cpu().sfr_bus().claimed(CPT0CN));
}

// Per mode: a step on the input is seen at the next sample (every rising-response time
// after power-up) and reaches CPnOUT the mode's response time later, rising or falling.
TEST(Comparators, OutputFollowsTheInputAfterTheModesResponseTime) {
    for (unsigned mode = 0; mode < 4; ++mode) {
        Program p;
        p.setup = fmt::format("mov 0x9D,#0x{:02X}", mode);
        Bench t{p};
        const uint64_t P = kRise[mode];
        // Power-up ends at t0 + 57; samples at t0 + 57 + kP. The rise comes one cycle after
        // sample 10, so sample 11 sees it; the fall one cycle after sample 20 + (rise delay).
        t.board.set(0, 1, 0, 1.0);
        t.board.set(0, 0, 0, 0.9);
        // t0 is known only after the run; the program's start time is deterministic, so
        // take it from a first bench.
        Bench probe{p};
        const Cycles t0 = probe.run_to_start();
        const uint64_t base = t0.n + kPowerUp;
        const uint64_t rise_in = base + 10 * P + 1, rise_seen = base + 11 * P, rise_out = rise_seen + kRise[mode];
        const uint64_t fall_in = base + 30 * P + 1, fall_seen = base + 31 * P, fall_out = fall_seen + kFall[mode];
        t.board.set(0, 0, rise_in, 1.1);
        t.board.set(0, 0, fall_in, 0.9);
        EXPECT_EQ(t.run_to_start(), t0);
        EXPECT_EQ(t.cmp().response_cycles(0, true), Cycles{kRise[mode]}) << "mode " << mode;
        EXPECT_EQ(t.cmp().response_cycles(0, false), Cycles{kFall[mode]}) << "mode " << mode;
        t.step_to(Cycles{base});
        t.cpu().write_direct(CPT0CN, CPEN);  // clear the false-edge flags
        EXPECT_EQ(t.step_until(CPT0CN, CPOUT, CPOUT, 4000), Cycles{rise_out}) << "mode " << mode;
        EXPECT_EQ(t.rd(CPT0CN), CPEN | CPOUT | RIF) << "RIF with the rising edge only";
        t.cpu().write_direct(CPT0CN, CPEN);
        EXPECT_EQ(t.step_until(CPT0CN, CPOUT, 0, 4000), Cycles{fall_out}) << "mode " << mode;
        EXPECT_EQ(t.rd(CPT0CN), CPEN | FIF) << "FIF with the falling edge only";
        // Nothing more without an input change.
        t.cpu().write_direct(CPT0CN, CPEN);
        t.step_to(Cycles{fall_out + 3 * P + 10});
        EXPECT_EQ(t.rd(CPT0CN), CPEN);
        EXPECT_EQ(t.cmp().report()["cp0"]["rising_edges"], 1);
        EXPECT_EQ(t.cmp().report()["cp0"]["falling_edges"], 1);
    }
}

// Hysteresis (SFR Def 9.1, Fig. 9.3): 0, 5, 10, 20 mV. With the output low it rises only
// above CP- + VHYP; with it high it falls only below CP- - VHYN. Each setting, both sides
// (HYN = 3 - HYP so that the two fields differ).
TEST(Comparators, HysteresisBandsForEverySetting) {
    const double hv[4] = {0.0, 0.005, 0.010, 0.020};
    for (unsigned hyp = 0; hyp < 4; ++hyp) {
        const unsigned hyn = 3 - hyp;
        const uint8_t hys = static_cast<uint8_t>(hyp << 2 | hyn);
        Program p;
        p.setup = "mov 0x9D,#0x00";  // mode 0: samples every 3 cycles
        p.start = fmt::format("mov 0x9B,#0x{:02X}", CPEN | hys);
        Bench probe{p};
        const uint64_t base = probe.run_to_start().n + kPowerUp;
        Bench t{p};
        const double vn = 1.0;
        t.board.set(0, 1, 0, vn);
        t.board.set(0, 0, 0, vn - 0.05);
        const uint64_t t1 = base + 30, t2 = base + 60, t3 = base + 90, t4 = base + 120;
        t.board.set(0, 0, t1, vn + hv[hyp] - 0.001);  // inside the band: stays low
        t.board.set(0, 0, t2, vn + hv[hyp] + 0.001);  // above: rises
        t.board.set(0, 0, t3, vn - hv[hyn] + 0.001);  // inside: stays high
        t.board.set(0, 0, t4, vn - hv[hyn] - 0.001);  // below: falls
        t.run_to_start();
        t.step_to(Cycles{base});
        t.cpu().write_direct(CPT0CN, CPEN | hys);
        // Samples at base + 3k: a step at base + 30 is seen at base + 30.
        t.step_to(Cycles{t2 - 1});
        EXPECT_EQ(t.rd(CPT0CN), CPEN | hys) << "HYP " << hyp << ": no edge inside the positive band";
        EXPECT_EQ(t.step_until(CPT0CN, CPOUT, CPOUT), Cycles{t2 + 3}) << "HYP " << hyp;
        t.step_to(Cycles{t4 - 1});
        EXPECT_EQ(t.rd(CPT0CN), CPEN | CPOUT | RIF | hys) << "HYN " << hyn << ": no edge inside the negative band";
        EXPECT_EQ(t.step_until(CPT0CN, CPOUT, 0), Cycles{t4 + 4}) << "HYN " << hyn;
        EXPECT_EQ(t.rd(CPT0CN), CPEN | RIF | FIF | hys);
    }
}

// A dip shorter than the falling response time is cancelled by the next sample: no edge,
// no flag (mode 3: samples every 54 cycles, falling response 177).
TEST(Comparators, PulseShorterThanTheResponseTimeDoesNotGetThrough) {
    Program p;
    p.setup = "mov 0x9D,#0x03";
    Bench probe{p};
    const uint64_t base = probe.run_to_start().n + kPowerUp;
    Bench t{p};
    t.board.set(0, 1, 0, 1.0);
    t.board.set(0, 0, 0, 1.2);
    t.board.set(0, 0, base + 54 * 2 - 1, 0.8);  // seen at sample 2
    t.board.set(0, 0, base + 54 * 3 - 1, 1.2);  // back at sample 3, before 2 * 54 + 177
    t.run_to_start();
    t.step_to(Cycles{base});
    EXPECT_TRUE(t.rd(CPT0CN) & CPOUT);
    t.cpu().write_direct(CPT0CN, CPEN);
    t.step_to(Cycles{base + 54 * 2 + 177 + 60});
    EXPECT_EQ(t.rd(CPT0CN), CPEN | CPOUT);
    EXPECT_EQ(t.cmp().report()["cp0"]["swallowed_pulses"], 1);
}

// DS p.85: a mode change while enabled gives false edges: both flags 2.3 us later.
TEST(Comparators, ModeChangeSetsBothFlagsAfterThePowerUpTime) {
    Bench t{Program{}};
    t.board.set(0, 0, 0, 1.2);
    t.board.set(0, 1, 0, 1.0);
    const Cycles t0 = t.run_to_start();
    t.step_to(t0 + Cycles{kPowerUp});
    t.cpu().write_direct(CPT0CN, CPEN);
    t.cpu().write_direct(CPT0MD, 0x01);
    const Cycles w = t.cpu().now();
    EXPECT_EQ(t.step_until(CPT0CN, RIF | FIF, RIF | FIF), w + Cycles{kPowerUp});
    EXPECT_TRUE(t.rd(CPT0CN) & CPOUT) << "the output keeps working";
    // Writing the same mode again is no change.
    t.cpu().write_direct(CPT0CN, CPEN);
    t.cpu().write_direct(CPT0MD, 0x01);
    t.step_to(t.cpu().now() + Cycles{2 * kPowerUp});
    EXPECT_EQ(t.rd(CPT0CN), CPEN | CPOUT);
}

// The interrupt: CP0 at 0x0063 (EIE1.5), CP1 at 0x006B (EIE1.6), requested by
// (RIF & RIE) | (FIF & FIE). The program enables the interrupt only after clearing the
// power-up flags; the flags are not cleared by vectoring (the ISR clears them).
TEST(Comparators, InterruptsAtTheirVectorsOnTheEnabledEdgeOnly) {
    for (unsigned n = 0; n < 2; ++n) {
        Program p;
        p.setup = "mov 0x9D,#0x10\n mov 0x9C,#0x10";  // CPnFIE, mode 0, both
        const char* cn = n == 0 ? "0x9B" : "0x9A";
        // Enable, wait 60 cycles (past power-up), clear the flags, enable the interrupt.
        p.start = fmt::format("mov {},#0x80", cn);
        std::string wait;
        for (int i = 0; i < 60; ++i) wait += "nop\n ";
        p.setup += "\n ljmp go\n go:";
        p.start += fmt::format("\n {} mov {},#0x80\n orl 0xE6,#0x{:02X}\n setb 0xAF", wait, cn, n == 0 ? 0x20 : 0x40);
        Bench probe{p};
        probe.run_to_start();
        const uint64_t t0 = probe.cpu().now().n;
        const uint64_t base = t0 + kPowerUp;
        Bench t{p};
        const unsigned pp = n == 0 ? 0 : 2, pn = pp + 1;
        t.board.set(0, pn, 0, 1.0);
        t.board.set(0, pp, 0, 0.9);
        t.board.set(0, pp, base + 100, 1.1);  // rising: sample base + 102 -> out at 105, no interrupt
        t.board.set(0, pp, base + 200, 0.9);  // falling: sample base + 201 -> out at 205
        const uint16_t vector = n == 0 ? 0x0063 : 0x006B;
        ASSERT_EQ(t.b.run_to(vector, 100'000), StopReason::StopAddress);
        // The falling edge at base + 205; the request is serviceable 2 clocks later, and the
        // LCALL to the vector takes 5 (the 7-clock minimum response of F41x §12.3).
        EXPECT_EQ(t.cpu().now().n, base + 205 + 7) << "CP" << n;
        EXPECT_EQ(t.rd(n == 0 ? CPT0CN : CPT1CN) & (RIF | FIF), RIF | FIF) << "flags not cleared on vectoring";
        t.b.run_to(0x0100 + 200, 10'000);  // well into the NOP sled
        EXPECT_EQ(t.cpu().iram()[n == 0 ? 0x40 : 0x42], 1) << "one interrupt: the rising edge has RIE = 0";
        EXPECT_EQ(t.cpu().iram()[n == 0 ? 0x40 : 0x42] + t.cpu().iram()[n == 0 ? 0x42 : 0x40], 1)
            << "the other comparator did not interrupt";
    }
}

// Interrupt enabled before the flags are cleared: the power-up false edges interrupt at
// once (the reason DS p.85 asks to clear them first).
TEST(Comparators, FalseEdgeFlagsInterruptWhenNotClearedFirst) {
    Program p;
    p.setup = "mov 0x9D,#0x22\n orl 0xE6,#0x20\n setb 0xAF";  // CP0RIE, mode 2, ECP0, EA
    Bench t{p};
    t.board.set(0, 0, 0, 0.5);
    t.board.set(0, 1, 0, 1.0);  // output low: no real edge ever
    const Cycles t0 = t.run_to_start();
    ASSERT_EQ(t.b.run_to(0x0063, 10'000), StopReason::StopAddress);
    EXPECT_EQ(t.cpu().now(), t0 + Cycles{kPowerUp + 7});
    EXPECT_EQ(t.cmp().report()["cp0"]["false_edge_sets"], 1);
}

// The crossbar outputs CP0 and CP0A (XBR0.CP0E | CP0AE): the first free pins after the
// skipped analog inputs; they follow CP0OUT in the cycle it changes.
TEST(Comparators, CrossbarOutputsFollowTheComparator) {
    Program p;
    // P0SKIP: P0.0-P0.3 (the inputs); XBR0 = CP0E | CP0AE; XBR1 = XBARE; P0.4/P0.5 push-pull.
    p.setup = "mov 0xD4,#0x0F\n mov 0xE1,#0x30\n mov 0xE2,#0x40\n mov 0xA4,#0x30\n mov 0x9D,#0x00";
    Bench probe{p};
    const uint64_t base = probe.run_to_start().n + kPowerUp;
    Bench t{p};
    t.board.set(0, 1, 0, 1.0);
    t.board.set(0, 0, 0, 0.9);
    t.board.set(0, 0, base + 30, 1.1);
    t.run_to_start();
    auto* ports = t.b.m.find<Ports>();
    ASSERT_TRUE(ports->signal_pin(XbarSignal::Cp0));
    EXPECT_EQ(*ports->signal_pin(XbarSignal::Cp0), (PinRef{0, 4}));
    EXPECT_EQ(*ports->signal_pin(XbarSignal::Cp0a), (PinRef{0, 5}));
    EXPECT_FALSE(ports->pin_output_level(0, 4)) << "a disabled or powering-up comparator drives low";
    // The step at base + 30 is a sample instant: the output rises at base + 33.
    t.step_to(Cycles{base + 60});
    EXPECT_TRUE(ports->pin_output_level(0, 4));
    EXPECT_TRUE(ports->pin_output_level(0, 5));
    std::vector<TestBoard::Output> rises;
    for (const auto& o : t.board.outputs)
        if (o.level && (o.pin == PinRef{0, 4} || o.pin == PinRef{0, 5})) rises.push_back(o);
    ASSERT_EQ(rises.size(), 2u) << "CP0 and CP0A rise once each";
    EXPECT_EQ(rises[0].at, Cycles{base + 33});
    EXPECT_EQ(rises[1].at, Cycles{base + 33});
    EXPECT_TRUE(t.rd(CPT0CN) & CPOUT);
}

// Comparator 0 as a reset source (DS §15.5): with RSTSRC.C0RSEF set, CP0 going low resets
// the part in that cycle; afterwards RSTSRC reads C0RSEF and CPT0CN its reset value.
// Comparator 1 cannot reset the part.
TEST(Comparators, Comparator0LowWithC0rsefResets) {
    Program p;
    p.setup = "mov 0x9D,#0x00\n mov 0x9A,#0x80";  // mode 0; CP1 on too (its input goes low)
    std::string wait;
    for (int i = 0; i < 60; ++i) wait += "nop\n ";
    p.start = "mov 0x9B,#0x80\n " + wait + "mov 0xEF,#0x22";  // after power-up: C0RSEF | PORSF
    Bench probe{p};
    const uint64_t base = probe.run_to_start().n + kPowerUp;
    Bench t{p};
    t.board.set(0, 0, 0, 1.2);
    t.board.set(0, 1, 0, 1.0);
    t.board.set(0, 2, 0, 1.2);
    t.board.set(0, 3, 0, 1.0);
    t.board.set(0, 2, base + 100, 0.8);  // CP1 falls: no reset
    t.board.set(0, 0, base + 200, 0.8);  // CP0: sample base + 201, output low at 205
    t.run_to_start();
    t.step_to(Cycles{base + 200});
    EXPECT_FALSE(t.rd(CPT1CN) & CPOUT) << "CP1 low";
    EXPECT_TRUE(t.cpu().resets().empty());
    t.step_to(Cycles{base + 206});
    ASSERT_EQ(t.cpu().resets().size(), 1u);
    EXPECT_EQ(t.cpu().resets()[0].at, Cycles{base + 205});
    EXPECT_EQ(t.cpu().resets()[0].cause, ResetCause::Comparator0);
    EXPECT_STREQ(to_string(t.cpu().resets()[0].cause), "comparator0");
    EXPECT_EQ(t.rd(RSTSRC), 0x20) << "C0RSEF names the cause";
    EXPECT_EQ(t.rd(CPT0CN), 0x00);
    EXPECT_EQ(t.rd(CPT0MX), 0xFF);
    ASSERT_EQ(t.b.run_to_self_jump(10'000), StopReason::SelfJump);
    EXPECT_EQ(t.cpu().iram()[0x30], 0x20) << "the firmware reads the cause";
    EXPECT_EQ(t.cmp().c0_resets(), 1u);
    EXPECT_EQ(t.cpu().resets().size(), 1u) << "CP0 is disabled after the reset: no reset loop";
}

// Selecting C0RSEF while CP0 is enabled and low resets at once; with CP0 disabled it
// does not (a disabled comparator cannot hold the part in reset).
TEST(Comparators, SelectingC0rsefWhileLowResetsAtOnce) {
    for (bool enable : {true, false}) {
        Program p;
        std::string wait;
        for (int i = 0; i < 60; ++i) wait += "nop\n ";
        p.start = std::string(enable ? "mov 0x9B,#0x80" : "mov 0x9B,#0x00") + "\n " + wait + "mov 0xEF,#0x22\n mov 0x31,#1";
        Bench t{p};
        t.board.set(0, 0, 0, 0.8);
        t.board.set(0, 1, 0, 1.0);
        t.run_to_start();
        t.b.run_to_self_jump(20'000);
        EXPECT_EQ(t.cpu().resets().size(), enable ? 1u : 0u);
        if (enable) EXPECT_EQ(t.cpu().iram()[0x30], 0x20);
        else EXPECT_EQ(t.cpu().iram()[0x31], 1);
    }
}

// Disabling drops the output at once, without a falling-edge flag.
TEST(Comparators, DisableDropsTheOutputWithoutAFlag) {
    Bench t{Program{}};
    t.board.set(0, 0, 0, 1.2);
    t.board.set(0, 1, 0, 1.0);
    const Cycles t0 = t.run_to_start();
    t.step_to(t0 + Cycles{kPowerUp});
    ASSERT_TRUE(t.rd(CPT0CN) & CPOUT);
    t.cpu().write_direct(CPT0CN, 0x00);
    EXPECT_EQ(t.rd(CPT0CN), 0x00);
    EXPECT_FALSE(t.cmp().wakes_from_suspend());
    t.cpu().write_direct(CPT0CN, CPEN);
    EXPECT_TRUE(t.cmp().wakes_from_suspend()) << "enabled, output low while powering up";
}

}  // namespace
}  // namespace iss::test

namespace iss::test {
namespace {

// STOP (PCON.1): only a reset ends it. CP0 keeps comparing (it is analog, DS p.84), so
// with C0RSEF its falling output resets the part; without, nothing can wake the core.
TEST(Comparators, InStopOnlyTheComparator0ResetCanWakeThePart) {
    for (bool c0rsef : {true, false}) {
        Program p;
        std::string wait;
        for (int i = 0; i < 60; ++i) wait += "nop\n ";
        p.start = "mov 0x9B,#0x80\n " + wait + (c0rsef ? "mov 0xEF,#0x22\n " : "") + "orl 0x87,#0x02";
        Bench probe{p};
        const uint64_t base = probe.run_to_start().n + kPowerUp;
        Bench t{p};
        t.board.set(0, 0, 0, 1.2);
        t.board.set(0, 1, 0, 1.0);
        t.board.set(0, 0, base + 1000, 0.8);  // mode 2 (reset): sampled every 9 cycles from base
        t.run_to_start();
        const StopReason r = t.b.run_to_self_jump(100'000);
        if (c0rsef) {
            EXPECT_EQ(r, StopReason::SelfJump);
            ASSERT_EQ(t.cpu().resets().size(), 1u);
            // Samples at base + 9k: base + 1008 sees the drop, the output falls 18 later.
            EXPECT_EQ(t.cpu().resets()[0].at, Cycles{base + 1008 + 18});
            EXPECT_EQ(t.cpu().iram()[0x30], 0x20);
        } else {
            EXPECT_EQ(r, StopReason::Halted);
            EXPECT_TRUE(t.cpu().resets().empty());
        }
    }
}

}  // namespace
}  // namespace iss::test

namespace iss::test {
namespace {

// End to end with SDCC: a C program sets up CP0 as the datasheet asks (enable, wait the
// power-up time, clear the flags, then enable the falling-edge interrupt) and counts
// falling edges of a square wave on P0.0 in the ISR until it has seen five.
TEST(Comparators, SdccProgramCountsFallingEdgesInTheInterrupt) {
    const Image img = compile_c(R"(
        #include <stdint.h>
        __sfr __at(0xD9) PCA0MD;
        __sfr __at(0xB2) OSCICN;
        __sfr __at(0xF1) P0MDIN;
        __sfr __at(0x9B) CPT0CN;
        __sfr __at(0x9D) CPT0MD;
        __sfr __at(0x9F) CPT0MX;
        __sfr __at(0xE6) EIE1;
        __sbit __at(0xAF) EA;
        __data __at(0x40) volatile uint8_t falls;
        __data __at(0x41) volatile uint8_t other;
        unsigned char _sdcc_external_startup(void) { PCA0MD &= ~0x40; return 0; }
        void cp0_isr(void) __interrupt(12) {
            if (CPT0CN & 0x10) falls++;
            else other++;                /* entered without a falling edge */
            CPT0CN &= ~0x30;
        }
        void main(void) {
            volatile uint8_t i;
            OSCICN = 0x87;
            P0MDIN = 0xFC;
            CPT0MX = 0x00;
            CPT0MD = 0x00;
            CPT0CN = 0x80;
            for (i = 0; i < 20; i++) ;   /* > 2.3 us */
            CPT0CN = 0x80;               /* clear the power-up flags */
            CPT0MD = 0x10;               /* CP0FIE */
            EIE1 |= 0x20;
            EA = 1;
            while (falls < 5) ;
            for (;;) ;
        }
    )");
    TestBoard board;
    board.set(0, 1, 0, 1.0);
    for (uint64_t k = 0; k < 40; ++k) board.set(0, 0, 5000 + 2000 * k, k % 2 ? 0.8 : 1.2);
    MachineBench b(img);
    b.m.set_board(&board);
    ASSERT_EQ(b.run_to_self_jump(200'000), StopReason::SelfJump);
    EXPECT_EQ(b.m.cpu().iram()[0x40], 5);
    EXPECT_EQ(b.m.cpu().iram()[0x41], 0) << "every interrupt had a falling edge: RIE = 0 and the power-up flags were cleared";
    const auto rep = b.m.find<Comparators>()->report()["cp0"];
    EXPECT_EQ(rep["falling_edges"], 5);
    EXPECT_TRUE(b.m.warnings().empty()) << b.m.warnings().dump();
}

}  // namespace
}  // namespace iss::test
