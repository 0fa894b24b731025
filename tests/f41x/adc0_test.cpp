// ADC0 (DS §5) and REF0CN (DS §7): conversion timing to the cycle for the tracking modes,
// codes for board voltages, justification, repeat-count accumulation, the temperature
// sensor, burst mode, the window detector and the ADC interrupts, the sampling instant,
// and the timer-overflow and CNVSTR start sources.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <optional>
#include <vector>

#include <fmt/format.h>

#include "f41x/adc0.h"
#include "asm.h"
#include "f41x/ports.h"

namespace iss::test {
namespace {

constexpr uint8_t ADC0CN = 0xE8;
constexpr uint8_t AD0INT = 0x20, AD0BUSY = 0x10, AD0WINT = 0x08;
[[maybe_unused]] constexpr uint16_t kStartAddr = 0x0100, kAfterStart = 0x0103;  // the start is a 3-byte MOV
constexpr uint16_t kEocVector = 0x0053;

// A board whose voltages are a function of time; it records every sampling request.
struct TestBoard : Board {
    std::function<double(unsigned, unsigned, Cycles)> volts = [](unsigned, unsigned, Cycles) { return 1.0; };
    struct Sample {
        unsigned port, pin;
        Cycles at;
    };
    std::vector<Sample> samples;
    std::optional<bool> p06;
    double vdd = 3.3, temp = 25.0;

    double analog_voltage(unsigned port, unsigned pin, Cycles at) override {
        samples.push_back({port, pin, at});
        return volts(port, pin, at);
    }
    std::optional<bool> pin_input(unsigned port, unsigned pin, Cycles) override {
        if (port == 0 && pin == 6) return p06;
        return std::nullopt;
    }
    double vdd_volts() const override { return vdd; }
    double temperature_c() const override { return temp; }
};

// The program: vectors, an init that selects P1.6 (analog) against the internal 2.2 V
// reference, `setup`, then `start` (a 3-byte instruction) at kStartAddr followed by `tail`
// (by default a sled of 1-cycle NOPs, so every cycle is an instruction boundary).
struct Program {
    std::string setup;
    std::string start = "mov 0xE8,#0x90";  // AD0EN | AD0BUSY
    std::string tail;
    std::string eoc_isr = "mov 0x41,0xE8\n inc 0x42\n clr 0xED\n reti";  // clr AD0INT
    std::string win_isr = "inc 0x40\n anl 0xE8,#0xF7\n reti";            // clr AD0WINT
    bool analog_p16 = true;

    std::string text() const {
        std::string nops;
        if (tail.empty())
            for (int i = 0; i < 1500; ++i) nops += " nop\n";
        return fmt::format(R"(
        .org 0x0000
            ljmp init
        .org 0x004B
            {}
        .org 0x0053
            {}
        .org 0x0080
        init:
            anl 0xD9,#0xBF      ; watchdog off
            {}
            mov 0xD1,#0x13      ; REF0CN: REFLV (2.2 V) | BIASE | REFBE
            mov 0xBB,#0x0E      ; ADC0MX = P1.6
            {}
            ljmp 0x0100
        .org 0x0100
            {}
            {}
        here: sjmp here
        )", win_isr, eoc_isr, analog_p16 ? "mov 0xF2,#0xBF      ; P1MDIN: P1.6 analog" : "", setup, start,
                           tail.empty() ? nops : tail);
    }
};

struct Bench {
    explicit Bench(const Program& p) : b(assemble(p.text())) { b.m.set_board(&board); }
    Adc0& adc() { return *b.m.find<Adc0>(); }
    Cpu& cpu() { return b.m.cpu(); }
    uint8_t iram(uint8_t a) { return cpu().iram()[a]; }
    // Runs to just after the convert-start instruction; returns its end (the start time).
    Cycles run_to_start() {
        EXPECT_EQ(b.run_to(kAfterStart, 1'000'000), StopReason::StopAddress);
        return cpu().now();
    }
    // Steps the NOP sled until ADC0CN reads AD0INT = 1; returns that cycle. Checks that
    // AD0BUSY reads 1 on every cycle before.
    Cycles step_until_int(uint64_t limit = 5000) {
        for (uint64_t i = 0; i < limit; ++i) {
            const uint8_t cn = cpu().read_direct(ADC0CN);
            if (cn & AD0INT) {
                EXPECT_FALSE(cn & AD0BUSY) << "AD0BUSY falls when AD0INT rises";
                return cpu().now();
            }
            EXPECT_TRUE(cn & AD0BUSY) << "at cycle " << cpu().now().n;
            if (!(cn & AD0BUSY)) return kNever;
            cpu().step();
        }
        return kNever;
    }
    bool warned(const std::string& needle) const {
        for (const auto& w : b.m.warnings())
            if (w["message"].get<std::string>().find(needle) != std::string::npos) return true;
        return false;
    }
    TestBoard board;
    MachineBench b;
};

uint16_t code_for(double vin, double vref) {
    return static_cast<uint16_t>(std::clamp(std::round(vin / vref * 4096), 0.0, 4095.0));
}

// The timing formula of the datasheet in SYSCLK cycles (BURSTEN = 0, FCLK = SYSCLK).
uint64_t conversion_cycles(unsigned ad0sc, unsigned ad0tm, unsigned ad0tk) {
    const uint64_t sar = ad0sc + 1;
    const uint64_t track = ad0tm == 2 ? 0 : (2u << ad0tk) * sar + 2;  // pre-tracking: none
    return track + 13 * sar + 2;
}

// Polls AD0INT, then stores ADC0CN, ADC0H, ADC0L at 0x30-0x32.
const char* kPollTail = R"(
    w:  mov a,0xE8
        jnb acc.5,w
        mov 0x30,0xE8
        mov 0x31,0xBE
        mov 0x32,0xBD
)";

struct TimingCase {
    unsigned ad0sc, ad0tm, ad0tk;
};

class Adc0Timing : public ::testing::TestWithParam<TimingCase> {};

TEST_P(Adc0Timing, ConversionCompletesAfterTheComputedNumberOfCycles) {
    const auto [sc, tm, tk] = GetParam();
    Program p;
    p.setup = fmt::format("mov 0xBC,#0x{:02X}\n mov 0xBA,#0x{:02X}\n mov 0xE8,#0x80", sc << 3, 0xF0 | tm << 2 | tk);
    Bench t(p);
    const Cycles s = t.run_to_start();
    EXPECT_EQ(t.adc().conversion_end(), s + Cycles{conversion_cycles(sc, tm, tk)});
    const Cycles rose = t.step_until_int();
    EXPECT_EQ(rose, s + Cycles{conversion_cycles(sc, tm, tk)});
    EXPECT_EQ(t.adc().conversions(), 1u);
}

INSTANTIATE_TEST_SUITE_P(Modes, Adc0Timing,
                         ::testing::Values(TimingCase{4, 1, 1},    // post-tracking, 4 SAR: 22 + 67
                                           TimingCase{0, 3, 3},    // dual-tracking, 16 SAR: 18 + 15
                                           TimingCase{2, 2, 3},    // pre-tracking: 0 + 41
                                           TimingCase{31, 3, 3},   // reset values: 514 + 418
                                           TimingCase{7, 1, 0}));  // post-tracking, 2 SAR: 18 + 106

TEST(Adc0, ResetTimingIsDualTrackingWithSarAtSysclkOver32) {
    // ADC0CF = 0xF8 (AD0SC = 31) and ADC0TK = 0xFF (dual-tracking, 16 SAR clocks).
    Program p;
    Bench t(p);
    EXPECT_EQ(t.cpu().read_direct(0xBC), 0xF8);
    EXPECT_EQ(t.cpu().read_direct(0xBA), 0xFF);
    EXPECT_EQ(t.cpu().read_direct(0xBB), 0x1F);
    const Cycles s = t.run_to_start();
    EXPECT_EQ(t.step_until_int(), s + Cycles{16 * 32 + 2 + 13 * 32 + 2});
}

TEST(Adc0, EndOfConversionInterruptHasTheMinimumLatency) {
    // Flag at E; recognised 2 clocks later at a NOP boundary; the vector LCALL takes 5.
    Program p;
    p.setup = "mov 0xBC,#0x20\n mov 0xBA,#0xF5\n mov 0xE6,#0x08\n setb 0xAF\n mov 0xE8,#0x80";
    Bench t(p);
    const Cycles s = t.run_to_start();
    ASSERT_EQ(t.b.run_to(kEocVector, 10'000), StopReason::StopAddress);
    EXPECT_EQ(t.cpu().now(), s + Cycles{conversion_cycles(4, 1, 1) + 7});
}

TEST(Adc0, CodeForBoardVoltageAndInternalReference) {
    Program p;
    p.setup = "mov 0xE8,#0x80";
    p.tail = kPollTail;
    Bench t(p);
    t.board.volts = [](unsigned port, unsigned pin, Cycles) { return port == 1 && pin == 6 ? 1.0 : 0.0; };
    t.b.run_for(5000);
    ASSERT_EQ(code_for(1.0, 2.2), 1862);
    EXPECT_EQ(t.iram(0x31), 1862 >> 8);
    EXPECT_EQ(t.iram(0x32), 1862 & 0xFF);
    EXPECT_TRUE(t.iram(0x30) & AD0INT);
    EXPECT_TRUE(t.b.m.warnings().empty()) << t.b.m.warnings().dump();
}

TEST(Adc0, ReferenceSelection) {
    // REF0CN: REFBE without REFLV = 1.5 V; REFSL = VDD.
    for (auto [ref, vref] : {std::pair{0x03, 1.5}, std::pair{0x0A, 3.3}, std::pair{0x13, 2.2}}) {
        Program p;
        p.setup = fmt::format("mov 0xD1,#0x{:02X}\n mov 0xE8,#0x80", ref);
        p.tail = kPollTail;
        Bench t(p);
        t.b.run_for(5000);
        const unsigned code = t.iram(0x31) << 8 | t.iram(0x32);
        EXPECT_EQ(code, code_for(1.0, vref)) << "REF0CN " << ref;
    }
}

TEST(Adc0, LeftJustifiedPutsTwelveBitsAtTheTop) {
    Program p;
    p.setup = "mov 0xE8,#0x84";       // AD0EN | AD0LJST
    p.start = "mov 0xE8,#0x94";
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    EXPECT_EQ(t.iram(0x31), (1862 << 4) >> 8);   // 0x74
    EXPECT_EQ(t.iram(0x32), (1862 << 4) & 0xFF); // 0x60
}

TEST(Adc0, SamplesThePinAtTheEndOfTracking) {
    // A ramp of 1 mV per cycle on P1.6; post-tracking with 4 SAR clocks of AD0SC = 4: the
    // voltage is the one at start + 22 cycles, and the board is asked exactly then.
    Program p;
    p.setup = "mov 0xBC,#0x20\n mov 0xBA,#0xF5\n mov 0xE8,#0x80";
    Bench t(p);
    t.board.volts = [](unsigned, unsigned, Cycles at) { return 1e-3 * static_cast<double>(at.n); };
    const Cycles s = t.run_to_start();
    const Cycles e = t.step_until_int();
    ASSERT_EQ(t.board.samples.size(), 1u);
    const Cycles sampled = s + Cycles{4 * 5 + 2};
    EXPECT_EQ(t.board.samples[0].at, sampled);
    EXPECT_EQ(t.board.samples[0].port, 1u);
    EXPECT_EQ(t.board.samples[0].pin, 6u);
    const unsigned code = t.cpu().read_direct(0xBE) << 8 | t.cpu().read_direct(0xBD);
    EXPECT_EQ(code, code_for(1e-3 * static_cast<double>(sampled.n), 2.2));
    EXPECT_NE(code, code_for(1e-3 * static_cast<double>(e.n), 2.2));
}

TEST(Adc0, RepeatCountFourAccumulatesAndFlagsOnlyTheLast) {
    // Not in burst mode: each start converts once; AD0INT after the fourth; the sum.
    Program p;
    p.setup = "mov 0xBC,#0x12\n mov 0xE8,#0x80";  // AD0SC = 2, AD0RPT = 01 (4)
    p.start = "mov r0,#0x30";
    p.tail = R"(
        mov r7,#4
    l:  mov 0xE8,#0x90
    b:  mov a,0xE8
        jb acc.4,b              ; until AD0BUSY falls
        mov @r0,a
        inc r0
        djnz r7,l
        mov 0x38,0xBE
        mov 0x39,0xBD
    )";
    Bench t(p);
    t.board.volts = [](unsigned, unsigned, Cycles) { return 1.0; };
    t.b.run_for(10000);
    for (int i = 0; i < 3; ++i) EXPECT_FALSE(t.iram(0x30 + i) & AD0INT) << "conversion " << i;
    EXPECT_TRUE(t.iram(0x33) & AD0INT);
    EXPECT_EQ(t.iram(0x38) << 8 | t.iram(0x39), 4 * 1862);
    EXPECT_EQ(t.adc().conversions(), 4u);
}

TEST(Adc0, BurstModeRunsTheSetFromOneStart) {
    // 24.5 MHz; burst clock 25 MHz, AD0SC = 8 (SAR 2.78 MHz), dual-tracking 16 SAR,
    // repeat 4, AD0EN = 1 (no power-up): 4 x (track + convert) on the burst clock.
    Program p;
    p.setup = "mov 0xB2,#0x87\n mov 0xBC,#0x42\n mov 0xE8,#0xC0";
    p.start = "mov 0xE8,#0xD0";
    Bench t(p);
    const Cycles s = t.run_to_start();
    const double fclk = 1 / 25e6, sar = 9 * fclk;
    const double one = (16 * sar + 2 * fclk) + (13 * sar + 2 * fclk);
    const Cycles rose = t.step_until_int();
    EXPECT_EQ(rose, s + t.b.m.clock().cycles_for(4 * one));
    EXPECT_EQ(t.cpu().read_direct(0xBE) << 8 | t.cpu().read_direct(0xBD), 4 * 1862);
    EXPECT_EQ(t.adc().conversions(), 4u);
    // The samples are one conversion apart, the first after one tracking period.
    ASSERT_EQ(t.board.samples.size(), 4u);
    EXPECT_EQ(t.board.samples[0].at, s + t.b.m.clock().cycles_for(16 * sar + 2 * fclk));
}

TEST(Adc0, BurstModeFromPowerDownWaitsThePowerUpTime) {
    // AD0EN = 0 in burst mode: (AD0PWR + 1) x 400 ns first; AD0PWR = 3 -> 1.6 us.
    Program p;
    p.setup = "mov 0xB2,#0x87\n mov 0xBC,#0x40\n mov 0xBA,#0x37\n mov 0xE8,#0x40";
    p.start = "mov 0xE8,#0x50";
    Bench t(p);
    const Cycles s = t.run_to_start();
    const double fclk = 1 / 25e6, sar = 9 * fclk;
    // ADC0TK = 0x37: AD0PWR = 3, AD0TM = 01 (post), AD0TK = 11 (16 SAR clocks).
    const double expect = 4 * 400e-9 + (16 * sar + 2 * fclk) + (13 * sar + 2 * fclk);
    EXPECT_EQ(t.step_until_int(), s + t.b.m.clock().cycles_for(expect));
    EXPECT_EQ(t.adc().conversions(), 1u);
}

TEST(Adc0, TemperatureSensorAt25C) {
    Program p;
    p.setup = "mov 0xD1,#0x17\n mov 0xBB,#0x18\n mov 0xE8,#0x80";  // TEMPE; ADC0MX = temp sensor
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    const uint16_t expect = code_for(0.900 + 2.95e-3 * 25.0, 2.2);
    ASSERT_EQ(expect, 1813);
    EXPECT_EQ(t.iram(0x31) << 8 | t.iram(0x32), expect);
    EXPECT_TRUE(t.b.m.warnings().empty()) << t.b.m.warnings().dump();
}

TEST(Adc0, TemperatureSensorDisabledReadsZeroAndWarns) {
    Program p;
    p.setup = "mov 0xBB,#0x18\n mov 0xE8,#0x80";
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    EXPECT_EQ(t.iram(0x31) << 8 | t.iram(0x32), 0);
    EXPECT_TRUE(t.warned("TEMPE"));
}

TEST(Adc0, VddGndAndReservedChannels) {
    // VDD against VDD clips to 4095; 11010-11111 is GND; P2.4 is reserved on the F411.
    for (auto [mx, ref, expect, warn] : {std::tuple{0x19, 0x0A, 4095, ""}, std::tuple{0x19, 0x13, 4095, ""},
                                         std::tuple{0x1F, 0x13, 0, ""}, std::tuple{0x14, 0x13, 0, "reserved"}}) {
        Program p;
        p.setup = fmt::format("mov 0xD1,#0x{:02X}\n mov 0xBB,#0x{:02X}\n mov 0xE8,#0x80", ref, mx);
        p.tail = kPollTail;
        Bench t(p);
        t.b.run_for(5000);
        EXPECT_EQ(t.iram(0x31) << 8 | t.iram(0x32), expect) << "ADC0MX " << mx;
        if (*warn) EXPECT_TRUE(t.warned(warn));
        else EXPECT_TRUE(t.b.m.warnings().empty()) << t.b.m.warnings().dump();
    }
    // VDD at 2.0 V against the 2.2 V reference.
    Program p;
    p.setup = "mov 0xBB,#0x19\n mov 0xE8,#0x80";
    p.tail = kPollTail;
    Bench t(p);
    t.board.vdd = 2.0;
    t.b.run_for(5000);
    EXPECT_EQ(t.iram(0x31) << 8 | t.iram(0x32), code_for(2.0, 2.2));
}

// Runs one conversion of 1.0 V (code 0x746) with the given window; returns ADC0CN after.
uint8_t window_run(unsigned gt, unsigned lt, bool ljst = false) {
    Program p;
    p.setup = fmt::format("mov 0xC4,#0x{:02X}\n mov 0xC3,#0x{:02X}\n mov 0xC6,#0x{:02X}\n mov 0xC5,#0x{:02X}\n"
                          " mov 0xE8,#0x{:02X}",
                          gt >> 8, gt & 0xFF, lt >> 8, lt & 0xFF, ljst ? 0x84 : 0x80);
    p.start = ljst ? "mov 0xE8,#0x94" : "mov 0xE8,#0x90";
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    return t.iram(0x30);
}

TEST(Adc0, WindowCompareInsideAndOutside) {
    // Reset limits (GT = 0xFFFF, LT = 0) never match.
    EXPECT_FALSE(window_run(0xFFFF, 0x0000) & AD0WINT);
    // GT < LT: inside, GT < x < LT (strict).
    EXPECT_TRUE(window_run(0x0100, 0x0800) & AD0WINT);
    EXPECT_FALSE(window_run(0x0746, 0x0800) & AD0WINT);
    EXPECT_FALSE(window_run(0x0100, 0x0746) & AD0WINT);
    EXPECT_TRUE(window_run(0x0745, 0x0747) & AD0WINT);
    // GT > LT: outside, x > GT or x < LT.
    EXPECT_FALSE(window_run(0x0800, 0x0100) & AD0WINT);
    EXPECT_TRUE(window_run(0x0745, 0x0100) & AD0WINT);
    EXPECT_TRUE(window_run(0x0F00, 0x0747) & AD0WINT);
    EXPECT_FALSE(window_run(0x0F00, 0x0746) & AD0WINT);
    // Left-justified data is compared as presented: 0x7460.
    EXPECT_TRUE(window_run(0x7400, 0x7500, true) & AD0WINT);
    EXPECT_FALSE(window_run(0x0100, 0x0800, true) & AD0WINT);
}

TEST(Adc0, WindowInterruptFires) {
    Program p;
    p.setup = "mov 0xC4,#0x01\n mov 0xC3,#0x00\n mov 0xC6,#0x08\n mov 0xC5,#0x00\n"
              " mov 0xE6,#0x04\n setb 0xAF\n mov 0xE8,#0x80";  // EWADC0, EA
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    EXPECT_EQ(t.iram(0x40), 1) << "the window ISR ran once";
    const int src = t.cpu().irq().find_source("ADC0_WINDOW");
    ASSERT_GE(src, 0);
    EXPECT_EQ(t.cpu().irq().count(static_cast<unsigned>(src)), 1u);
    EXPECT_FALSE(t.cpu().read_direct(ADC0CN) & AD0WINT) << "cleared by the ISR";
    EXPECT_TRUE(t.cpu().read_direct(ADC0CN) & AD0INT) << "AD0INT is polled, not cleared";
}

TEST(Adc0, Ad0intIsNotClearedByHardware) {
    Program p;
    p.setup = "mov 0xE6,#0x08\n setb 0xAF\n mov 0xE8,#0x80";
    Bench t(p);
    t.b.run_for(5000);
    EXPECT_TRUE(t.iram(0x41) & AD0INT) << "AD0INT still set inside the ISR";
    EXPECT_EQ(t.iram(0x42), 1) << "the ISR cleared it, so it ran once";

    // An ISR that does not clear AD0INT is entered again and again.
    Program q = p;
    q.eoc_isr = "inc 0x42\n reti";
    Bench u(q);
    u.b.run_for(5000);
    EXPECT_GT(u.iram(0x42), 10);
    EXPECT_TRUE(u.cpu().read_direct(ADC0CN) & AD0INT);
}

TEST(Adc0, StartWithAd0enClearIsIgnoredWithAWarning) {
    Program p;
    p.start = "mov 0xE8,#0x10";  // AD0BUSY without AD0EN
    Bench t(p);
    t.run_to_start();
    EXPECT_FALSE(t.cpu().read_direct(ADC0CN) & AD0BUSY);
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    t.b.run_for(2000);
    EXPECT_EQ(t.adc().conversions(), 0u);
    EXPECT_TRUE(t.warned("AD0EN = 0"));
}

TEST(Adc0, WritingAd0busyDuringAConversionIsIgnored) {
    Program p;
    p.setup = "mov 0xBC,#0x20\n mov 0xE8,#0x80";
    p.tail = " mov 0xE8,#0x90\n";
    for (int i = 0; i < 800; ++i) p.tail += " nop\n";
    Bench t(p);
    const Cycles s = t.run_to_start();
    const Cycles end = t.adc().conversion_end();
    EXPECT_EQ(end, s + Cycles{conversion_cycles(4, 3, 3)});
    t.cpu().step();  // the second start, 3 cycles later
    EXPECT_EQ(t.adc().conversion_end(), end);
    t.b.run_for(800);
    EXPECT_EQ(t.adc().conversions(), 1u);
}

TEST(Adc0, IdleAdcSchedulesNothingAndReportsCounts) {
    Program p;
    p.setup = "mov 0xE8,#0x80";
    p.tail = kPollTail;
    Bench t(p);
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    t.b.run_for(5000);
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    const auto r = t.adc().report();
    EXPECT_EQ(r["conversions"], 1);
    EXPECT_EQ(r["per_channel"]["P1.6"], 1);
}

TEST(Adc0, ResetStopsAConversion) {
    Program p;
    p.setup = "mov 0xE8,#0x80";
    Bench t(p);
    t.run_to_start();
    ASSERT_NE(t.adc().conversion_end(), kNever);
    t.cpu().reset(ResetCause::Software);
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    EXPECT_EQ(t.cpu().read_direct(ADC0CN), 0x00);
    EXPECT_EQ(t.cpu().read_direct(0xC4), 0xFF);
    EXPECT_EQ(t.cpu().read_direct(0xC3), 0xFF);
}

// --- Needs the Ports block (P0MDIN/P1MDIN, pin listeners).

TEST(Adc0, DigitalPinConvertsButWarnsOnce) {
    Program p;
    p.analog_p16 = false;  // P1MDIN stays 0xFF: P1.6 is a digital pin
    p.setup = "mov 0xE8,#0x80";
    p.tail = kPollTail;
    Bench t(p);
    t.b.run_for(5000);
    EXPECT_EQ(t.iram(0x31) << 8 | t.iram(0x32), 1862);
    EXPECT_TRUE(t.warned("ADC0 input P1.6 is a digital pin"));
}

TEST(Adc0, CnvstrRisingEdgeStartsAConversion) {
    Program p;
    p.setup = "mov 0xBC,#0x10\n mov 0xBA,#0xF8";  // AD0SC = 2, pre-tracking
    p.start = "mov 0xE8,#0x82";                    // AD0EN, AD0CM = 10: CNVSTR
    Bench t(p);
    auto* ports = t.b.m.find<Ports>();
    ASSERT_NE(ports, nullptr);
    t.board.p06 = false;
    ports->board_changed(0, 6, t.cpu().now());
    const Cycles s0 = t.run_to_start();
    t.b.run_for(10);
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    const Cycles edge = t.cpu().now();
    ASSERT_GT(edge, s0);
    t.board.p06 = true;
    ports->board_changed(0, 6, edge);
    EXPECT_EQ(t.adc().conversion_end(), edge + Cycles{conversion_cycles(2, 2, 0)});
    t.b.run_for(100);
    EXPECT_EQ(t.adc().conversions(), 1u);
    // The falling edge does nothing; the next rising edge converts again.
    t.board.p06 = false;
    ports->board_changed(0, 6, t.cpu().now());
    EXPECT_EQ(t.adc().conversion_end(), kNever);
    t.board.p06 = true;
    ports->board_changed(0, 6, t.cpu().now());
    EXPECT_NE(t.adc().conversion_end(), kNever);
    t.b.run_for(100);
    EXPECT_EQ(t.adc().conversions(), 2u);
}

// --- Needs the Timers block (overflow listeners).

// Timer 2/3 overflows start conversions with pre-tracking (the sample is the start).
TEST(Adc0, Timer2SixteenBitOverflowStartsConversions) {
    Program p;
    // CKCON.T2ML: Timer 2 on SYSCLK; reload 0xFF00 (256 cycles); TMR2 = 0xFFF0.
    p.setup = "mov 0x8E,#0x10\n mov 0xCA,#0x00\n mov 0xCB,#0xFF\n mov 0xCC,#0xF0\n mov 0xCD,#0xFF\n"
              " mov 0xBC,#0x10\n mov 0xBA,#0xF8\n mov 0xE8,#0x83";  // AD0CM = 11: Timer 2
    p.start = "mov 0xC8,#0x04";                                   // TR2
    Bench t(p);
    const Cycles tr2 = t.run_to_start();
    t.b.run_for(1000);
    ASSERT_GE(t.board.samples.size(), 3u);
    EXPECT_EQ(t.board.samples[0].at, tr2 + Cycles{16});
    for (size_t i = 1; i < t.board.samples.size(); ++i)
        EXPECT_EQ(t.board.samples[i].at - t.board.samples[i - 1].at, Cycles{256});
    EXPECT_EQ(t.adc().conversions(), t.board.samples.size());
}

TEST(Adc0, Timer2SplitModeUsesTheLowByteOverflow) {
    Program p;
    // Split: low byte reload 0xC0 (64 cycles), starts at 0xF0; the high byte overflows
    // every 8 cycles and must not start anything.
    p.setup = "mov 0x8E,#0x30\n mov 0xCA,#0xC0\n mov 0xCB,#0xF8\n mov 0xCC,#0xF0\n mov 0xCD,#0xF8\n"
              " mov 0xBC,#0x10\n mov 0xBA,#0xF8\n mov 0xE8,#0x83";
    p.start = "mov 0xC8,#0x0C";  // T2SPLIT | TR2
    Bench t(p);
    const Cycles t0 = t.run_to_start();
    t.b.run_for(400);
    ASSERT_GE(t.board.samples.size(), 3u);
    EXPECT_EQ(t.board.samples[0].at, t0 + Cycles{16});
    for (size_t i = 1; i < t.board.samples.size(); ++i)
        EXPECT_EQ(t.board.samples[i].at - t.board.samples[i - 1].at, Cycles{64});
    EXPECT_FALSE(t.warned("in progress")) << t.b.m.warnings().dump();
}

TEST(Adc0, Timer3OverflowStartsConversions) {
    Program p;
    p.setup = "mov 0x8E,#0x40\n mov 0x92,#0x00\n mov 0x93,#0xFF\n mov 0x94,#0xF0\n mov 0x95,#0xFF\n"
              " mov 0xBC,#0x10\n mov 0xBA,#0xF8\n mov 0xE8,#0x81";  // AD0CM = 01: Timer 3
    p.start = "mov 0x91,#0x04";                                   // TR3
    Bench t(p);
    const Cycles tr3 = t.run_to_start();
    t.b.run_for(1000);
    ASSERT_GE(t.board.samples.size(), 3u);
    EXPECT_EQ(t.board.samples[0].at, tr3 + Cycles{16});
    EXPECT_EQ(t.board.samples[1].at - t.board.samples[0].at, Cycles{256});
}

}  // namespace
}  // namespace iss::test
