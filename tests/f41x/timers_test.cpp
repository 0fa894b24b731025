// Timers 0-3 (C8051F41x DS §24, c8051f41x.md §5.3) and the 8052's Timer 2: exact overflow
// cycles with the free-running prescalers (ticks at multiples of N from the reset), the
// interrupt response (7 clocks on a NOP sled, F41x §12.3), auto-reload, 13-bit and split
// modes, CKCON, GATE, counter mode, and Timer 2/3 flags that hardware never clears.
#include <gtest/gtest.h>

#include <map>

#include "asm.h"
#include "f41x/ports.h"
#include "f41x/timers.h"

namespace iss::test {
namespace {

constexpr uint8_t TCON = 0x88, TMOD = 0x89, TL0 = 0x8A, TL1 = 0x8B, TH0 = 0x8C, TH1 = 0x8D, CKCON = 0x8E;
constexpr uint8_t TMR2CN = 0xC8, TMR2RLL = 0xCA, TMR2RLH = 0xCB, TMR2L = 0xCC, TMR2H = 0xCD;
[[maybe_unused]] constexpr uint8_t TMR3CN = 0x91, TMR3RLL = 0x92, TMR3RLH = 0x93, TMR3L = 0x94, TMR3H = 0x95;
constexpr uint8_t T2CON = 0xC8, RCAP2L = 0xCA, RCAP2H = 0xCB, TL2 = 0xCC, TH2 = 0xCD;
constexpr uint8_t IE = 0xA8, EIE1 = 0xE6, P0 = 0x80, XBR1 = 0xE2;
constexpr uint8_t TF1 = 0x80, TR1 = 0x40, TF0 = 0x20, TR0 = 0x10;
constexpr uint8_t T0M = 0x04, T1M = 0x08, T2ML = 0x10, T2MH = 0x20, T3ML = 0x40;
constexpr uint8_t TFH = 0x80, TFL = 0x40, TFLEN = 0x20, TSPLIT = 0x08, TR = 0x04;
[[maybe_unused]] constexpr uint8_t EA = 0x80, ET0 = 0x02, ET2 = 0x20, ET3 = 0x80;
constexpr uint8_t XBARE = 0x40, T0E = 0x10;
constexpr unsigned kTimer2Source = 5, kTimer3Source = 14;

// A NOP sled at 0x0100 (flash is all zeros = NOP): every cycle is an instruction
// boundary, so run_for() stops exactly where asked. The vectors are NOPs too; nothing runs
// through them unless an interrupt is taken. The watchdog is turned off first.
constexpr const char* kSled = "ljmp 0x0100\n .org 0x0100\n mov 0xD9,#0x00\n";
constexpr uint64_t kSledStart = 5 + 3;  // LJMP + MOV

const Image& sled_image() {
    static const Image img = assemble(kSled);
    return img;
}

struct Sled {
    explicit Sled(DeviceKind kind = DeviceKind::C8051F411) : b(sled_image(), kind) {
        b.run_for(kSledStart);
        timers = b.m.find<Timers>();
    }
    Cpu& cpu() { return b.m.cpu(); }
    uint8_t rd(uint8_t a) { return cpu().read_direct(a); }
    void wr(uint8_t a, uint8_t v) { cpu().write_direct(a, v); }
    uint64_t now() { return cpu().now().n; }
    MachineBench b;
    Timers* timers;
};

struct Overflow {
    unsigned timer;
    bool low;
    uint64_t at;
    bool operator==(const Overflow&) const = default;
};

std::vector<Overflow>* record(Timers* t, unsigned timer, std::vector<Overflow>& into) {
    t->add_overflow_listener(timer, [&into](unsigned n, bool low, Cycles at) { into.push_back({n, low, at.n}); });
    return &into;
}

TEST(Timers, Timer0Mode1OverflowsExactly65536x12ClocksAfterTr0AndVectorsTo000B) {
    // TR0 is set at cycle 24, a multiple of 12, so the free-running SYSCLK/12 prescaler
    // (CKCON = 0) puts the 65536th tick exactly 65536 * 12 clocks later.
    MachineBench b(assemble(R"(
        ljmp main
        .org 0x000B
        sjmp .
        .org 0x0040
    main:
        mov 0xD9,#0x00      ; watchdog off
        mov 0x89,#0x01      ; TMOD: timer 0 mode 1
        mov 0xA8,#0x82      ; IE: EA | ET0
        nop
        nop
        nop
        nop
        nop
        nop
        nop
        nop
        setb 0x8C           ; TR0
    started:
        sjmp started
    )"));
    std::vector<Overflow> ov;
    record(b.m.find<Timers>(), 0, ov);
    ASSERT_EQ(b.run_to(0x0053), StopReason::StopAddress);
    const uint64_t t0 = b.m.cpu().now().n;
    ASSERT_EQ(t0, 24u) << "5 (LJMP) + 3 x 3 (MOV) + 8 (NOP) + 2 (SETB)";
    ASSERT_EQ(b.run_to(0x000B), StopReason::StopAddress);
    const uint64_t t_ov = t0 + 65536 * 12;
    ASSERT_EQ(ov.size(), 1u);
    EXPECT_EQ(ov[0], (Overflow{0, false, t_ov}));
    // The request is serviceable 2 clocks after the overflow; the 4-clock SJMP loop puts
    // boundaries at t0 + 4k; the vector (LCALL) takes 5.
    const uint64_t boundary = t0 + (t_ov + 2 - t0 + 3) / 4 * 4;
    EXPECT_EQ(b.m.cpu().now().n, boundary + 5);
    EXPECT_EQ(b.m.cpu().read_direct(TCON) & TF0, 0) << "TF0 is cleared by hardware on vectoring";
    EXPECT_EQ(b.m.cpu().irq().count(1), 1u);
}

TEST(Timers, Timer0InterruptIsTakenSevenClocksAfterTheOverflowAndThePrescalerIsFreeRunning) {
    MachineBench b(assemble(R"(
        ljmp main
        .org 0x0040
    main:
        mov 0xD9,#0x00
        mov 0x89,#0x01      ; TMOD: mode 1
        mov 0x8C,#0xFF      ; TH0
        mov 0x8A,#0xFE      ; TL0: 2 ticks to the overflow
        mov 0xA8,#0x82      ; EA | ET0
        setb 0x8C           ; TR0 at cycle 22
    )"));
    ASSERT_EQ(b.run_to(0x0051), StopReason::StopAddress);
    ASSERT_EQ(b.m.cpu().now().n, 22u);
    // SYSCLK/12 ticks come at 24, 36, ... (not 34, 46: TR0 does not restart the divider).
    ASSERT_EQ(b.run_to(0x000B), StopReason::StopAddress);
    EXPECT_EQ(b.m.cpu().now().n, 36u + 7u) << "overflow at 36, vector reached after the 7-clock minimum response";
}

TEST(Timers, Timer1Mode2ReloadsFromTh1EveryPeriod) {
    Sled s;
    std::vector<Overflow> ov;
    record(s.timers, 1, ov);
    s.wr(CKCON, T1M);
    s.wr(TMOD, 0x20);  // timer 1 mode 2
    s.wr(TH1, 0x9C);   // period 100
    s.wr(TL1, 0xF0);   // 16 ticks to the first overflow
    s.wr(TCON, TR1);
    const uint64_t t0 = s.now();
    s.b.run_for(1000);
    ASSERT_EQ(ov.size(), 10u);
    for (unsigned k = 0; k < ov.size(); ++k) EXPECT_EQ(ov[k], (Overflow{1, false, t0 + 16 + 100 * k}));
    EXPECT_EQ(s.rd(TL1), 0x9C + 84) << "84 ticks since the reload at t0 + 916";
    EXPECT_TRUE(s.rd(TCON) & TF1);
    const auto baud = s.timers->t1_baud_source();
    ASSERT_TRUE(baud);
    EXPECT_EQ(baud->period.n, 100u);
    EXPECT_EQ((baud->reference.n - (t0 + 16)) % 100, 0u);
}

TEST(Timers, OverflowFlagsAreComputedLazilyWithoutEvents) {
    Sled s;
    s.wr(CKCON, T1M);
    s.wr(TMOD, 0x20);
    s.wr(TH1, 0x9C);
    s.wr(TL1, 0xF0);
    s.wr(TCON, TR1);
    EXPECT_EQ(s.timers->next_event(), kNever) << "no interrupt, no listener: nothing to schedule";
    s.b.run_for(15);
    EXPECT_EQ(s.rd(TCON) & TF1, 0);
    s.b.run_for(1);
    EXPECT_EQ(s.rd(TCON) & TF1, TF1) << "overflow at exactly 16 ticks";
    // Enabling the interrupt schedules the next overflow; disabling it drops the event.
    s.wr(IE, EA | 0x08);
    EXPECT_EQ(s.timers->next_event().n, s.now() + 100);
    s.wr(IE, 0x00);
    EXPECT_EQ(s.timers->next_event(), kNever);
}

TEST(Timers, Mode0Is13BitsAndKeepsTheUpperTl0Bits) {
    Sled s;
    s.wr(CKCON, T0M);
    s.wr(TMOD, 0x00);
    s.wr(TH0, 0xFF);
    s.wr(TL0, 0xFC);  // upper bits 111 kept; count = 0xFF << 5 | 0x1C = 8188
    s.wr(TCON, TR0);
    s.b.run_for(3);
    EXPECT_EQ(s.rd(TL0), 0xFF);
    EXPECT_EQ(s.rd(TH0), 0xFF);
    EXPECT_EQ(s.rd(TCON) & TF0, 0);
    s.b.run_for(1);
    EXPECT_EQ(s.rd(TCON) & TF0, TF0) << "8192 - 8188 = 4 ticks";
    EXPECT_EQ(s.rd(TH0), 0x00);
    EXPECT_EQ(s.rd(TL0), 0xE0);
    s.b.run_for(40);
    EXPECT_EQ(s.rd(TH0), 0x01);
    EXPECT_EQ(s.rd(TL0), 0xE8);
}

TEST(Timers, Mode3SplitsTimer0WhileTimer1RunsWithoutTf1) {
    Sled s;
    std::vector<Overflow> ov0, ov1;
    record(s.timers, 0, ov0);
    record(s.timers, 1, ov1);
    s.wr(CKCON, T0M | T1M);
    s.wr(TMOD, 0x23);  // timer 1 mode 2, timer 0 mode 3
    s.wr(TL0, 0xF0);   // 16 to its overflow
    s.wr(TH0, 0xE0);   // 32 to its overflow
    s.wr(TH1, 0xF6);   // period 10
    s.wr(TL1, 0xF6);
    s.wr(TCON, TR0);   // TR1 = 0: TH0 stopped; timer 1 runs by its mode alone
    EXPECT_TRUE(s.timers->split(0));
    const uint64_t t0 = s.now();
    s.b.run_for(20);
    EXPECT_EQ(s.rd(TCON) & (TF0 | TF1), TF0) << "TL0 overflowed; timer 1's overflows set no TF1";
    EXPECT_EQ(s.rd(TL0), 4);
    EXPECT_EQ(s.rd(TH0), 0xE0);
    ASSERT_EQ(ov0.size(), 1u);
    EXPECT_EQ(ov0[0], (Overflow{0, true, t0 + 16}));
    EXPECT_EQ(ov1, (std::vector<Overflow>{{1, false, t0 + 10}, {1, false, t0 + 20}}));
    const auto baud = s.timers->t1_baud_source();
    ASSERT_TRUE(baud) << "timer 1 still clocks the UART";
    EXPECT_EQ(baud->period.n, 10u);

    s.wr(TCON, s.rd(TCON) | TR1);  // TH0 runs on TR1 and sets TF1
    const uint64_t t1 = s.now();
    s.b.run_for(31);
    EXPECT_EQ(s.rd(TCON) & TF1, 0);
    s.b.run_for(1);
    EXPECT_EQ(s.rd(TCON) & TF1, TF1);
    EXPECT_EQ(s.rd(TH0), 0);
    EXPECT_EQ(ov0.back(), (Overflow{0, false, t1 + 32}));
}

TEST(Timers, CkconSelectsSysclkOver4Over48Over12AndSysclk) {
    Sled s;  // now = 8
    s.b.run_for(5);  // 13
    s.wr(TMOD, 0x01);
    s.wr(CKCON, 0x01);  // SYSCLK/4
    s.wr(TCON, TR0);    // at 13
    s.b.run_for(100);   // 113: ticks at 16, 20, ..., 112
    EXPECT_EQ(s.rd(TL0), 25);
    s.wr(CKCON, 0x02);  // SYSCLK/48
    s.b.run_for(1000);  // 1113: ticks at 144, ..., 1104
    EXPECT_EQ(s.rd(TL0), 25 + 21);
    s.wr(CKCON, T0M);   // SYSCLK
    s.b.run_for(10);
    EXPECT_EQ(s.rd(TL0), 25 + 21 + 10);
    s.wr(CKCON, 0x00);  // SYSCLK/12
    s.b.run_for(120);   // 1243: ticks at 1128, ..., 1236
    EXPECT_EQ(s.rd(TL0), 25 + 21 + 10 + 10);
    EXPECT_TRUE(s.b.m.warnings().empty()) << s.b.m.warnings().dump();
    s.wr(CKCON, 0x03);  // ExtOsc/8: not fitted
    s.b.run_for(100);
    EXPECT_EQ(s.rd(TL0), 66);
    ASSERT_EQ(s.b.m.warnings().size(), 1u);
    EXPECT_EQ(s.b.m.warnings()[0]["kind"], "timer");
}

TEST(Timers, GateCountsOnlyWhileInt0IsActive) {
    Sled s;
    s.wr(XBR1, XBARE);  // port drivers on, so the P0.1 latch can pull the pin low
    s.wr(CKCON, T0M);
    s.wr(TMOD, 0x09);   // GATE0 | mode 1
    s.wr(TCON, TR0);
    s.b.run_for(50);
    EXPECT_EQ(s.rd(TL0), 0) << "/INT0 = P0.1 (IT01CF reset) is high: inactive";
    s.wr(P0, 0xFD);     // P0.1 low: /INT0 active (active low)
    s.b.run_for(100);
    s.wr(P0, 0xFF);
    s.b.run_for(50);
    EXPECT_EQ(s.rd(TL0), 100);
    s.wr(TMOD, 0x01);   // GATE off: TR0 alone
    s.b.run_for(7);
    EXPECT_EQ(s.rd(TL0), 107);
}

struct PinBoard : Board {
    std::map<std::pair<unsigned, unsigned>, bool> drive;
    Ports* ports = nullptr;
    std::optional<bool> pin_input(unsigned port, unsigned pin, Cycles) override {
        auto it = drive.find({port, pin});
        if (it == drive.end()) return std::nullopt;
        return it->second;
    }
    void set(unsigned port, unsigned pin, bool level, Cycles at) {
        drive[{port, pin}] = level;
        ports->board_changed(port, pin, at);
    }
};

TEST(Timers, GateFollowsABoardDrivenInt0) {
    Sled s;
    PinBoard board;
    board.ports = s.b.m.find<Ports>();
    s.b.m.set_board(&board);
    s.wr(CKCON, T0M);
    s.wr(TMOD, 0x09);
    s.wr(TCON, TR0);
    board.set(0, 1, false, s.cpu().now());
    s.b.run_for(33);
    board.set(0, 1, true, s.cpu().now());
    s.b.run_for(10);
    EXPECT_EQ(s.rd(TL0), 33);
}

TEST(Timers, CounterModeCountsFallingEdgesOnTheT0Pin) {
    Sled s;
    PinBoard board;
    board.ports = s.b.m.find<Ports>();
    s.b.m.set_board(&board);
    s.wr(XBR1, XBARE | T0E);
    const auto pin = board.ports->signal_pin(XbarSignal::T0);
    ASSERT_TRUE(pin);
    s.wr(TMOD, 0x05);  // C/T0 | mode 1
    s.wr(TH0, 0xFF);
    s.wr(TL0, 0xFD);   // 3 edges to the overflow
    s.wr(TCON, TR0);
    board.set(pin->port, pin->pin, true, s.cpu().now());
    for (int i = 0; i < 2; ++i) {
        s.b.run_for(4);
        board.set(pin->port, pin->pin, false, s.cpu().now());
        s.b.run_for(4);
        board.set(pin->port, pin->pin, true, s.cpu().now());
    }
    EXPECT_EQ(s.rd(TL0), 0xFF) << "two falling edges, the rising ones do not count";
    EXPECT_EQ(s.rd(TCON) & TF0, 0);
    s.b.run_for(4);
    board.set(pin->port, pin->pin, false, s.cpu().now());
    EXPECT_EQ(s.rd(TCON) & TF0, TF0);
    EXPECT_EQ(s.rd(TL0), 0x00);
    EXPECT_EQ(s.rd(TH0), 0x00);
    s.b.run_for(1000);
    EXPECT_EQ(s.rd(TL0), 0x00) << "no edges, no counts: time does not clock a counter";
}

TEST(Timers, Timer2AutoReloadsAndItsFlagsAreNotClearedByHardware) {
    MachineBench b(assemble(R"(
        ljmp main
        .org 0x0040
    main:
        mov 0xD9,#0x00
        mov 0x8E,#0x10      ; CKCON: T2ML (SYSCLK)
        mov 0xCA,#0x00      ; TMR2RLL
        mov 0xCB,#0xFF      ; TMR2RLH: reload 0xFF00
        mov 0xCC,#0xF0      ; TMR2L
        mov 0xCD,#0xFF      ; TMR2H: 16 ticks to the overflow
        mov 0xA8,#0xA0      ; EA | ET2
        mov 0xC8,#0x04      ; TMR2CN: TR2 at cycle 29
    )"));
    ASSERT_EQ(b.run_to(0x0058), StopReason::StopAddress);
    ASSERT_EQ(b.m.cpu().now().n, 29u);
    ASSERT_EQ(b.run_to(0x002B), StopReason::StopAddress);
    EXPECT_EQ(b.m.cpu().now().n, 29u + 16u + 7u);
    auto& c = b.m.cpu();
    EXPECT_EQ(c.read_direct(TMR2CN) & (TFH | TFL), TFH | TFL)
        << "TF2H set and kept; TF2L set too: the low byte wrapped at the overflow";
    EXPECT_EQ(c.read_direct(TMR2L), 7) << "reloaded to 0xFF00, 7 ticks since";
    EXPECT_EQ(c.read_direct(TMR2H), 0xFF);
}

TEST(Timers, Timer2Tf2lInterruptsOnlyWithTf2len) {
    Sled s;
    s.wr(IE, EA | ET2);
    s.wr(CKCON, T2ML);
    s.wr(TMR2L, 0xF8);
    s.wr(TMR2H, 0x00);
    s.wr(TMR2CN, TR);
    s.b.run_for(20);
    EXPECT_EQ(s.rd(TMR2CN) & (TFH | TFL), TFL) << "low byte wrapped after 8 ticks";
    EXPECT_EQ(s.cpu().irq().count(kTimer2Source), 0u) << "TF2LEN = 0: no interrupt";
    EXPECT_EQ(s.rd(TMR2H), 0x01);
    EXPECT_EQ(s.rd(TMR2L), 0x0C);
    s.wr(TMR2CN, TR | TFLEN);  // clears TF2L
    const uint64_t t1 = s.now();
    // The next low-byte wrap is 256 - 0x0C = 244 ticks away.
    EXPECT_EQ(s.timers->next_event().n, t1 + 244);
    ASSERT_EQ(s.b.run_to(0x002B), StopReason::StopAddress);
    EXPECT_EQ(s.now(), t1 + 244 + 7) << "the TF2L request line is dated at the wrap";
    EXPECT_EQ(s.cpu().irq().count(kTimer2Source), 1u);
    EXPECT_EQ(s.rd(TMR2CN) & TFL, TFL);
}

TEST(Timers, Timer2SplitModeRunsTheLowByteAlwaysAndTheHighByteOnTr2) {
    Sled s;
    std::vector<Overflow> ov;
    record(s.timers, 2, ov);
    s.wr(CKCON, T2ML | T2MH);
    s.wr(TMR2RLL, 0xF0);  // period 16
    s.wr(TMR2RLH, 0xE0);  // period 32
    s.wr(TMR2L, 0xF0);
    s.wr(TMR2H, 0xE0);
    s.wr(TMR2CN, TSPLIT);
    EXPECT_TRUE(s.timers->split(2));
    const uint64_t t0 = s.now();
    s.b.run_for(40);
    EXPECT_EQ(s.rd(TMR2CN) & (TFH | TFL), TFL);
    EXPECT_EQ(s.rd(TMR2L), 0xF0 + 8);
    EXPECT_EQ(s.rd(TMR2H), 0xE0) << "TR2 = 0 holds the high byte";
    EXPECT_EQ(ov, (std::vector<Overflow>{{2, true, t0 + 16}, {2, true, t0 + 32}}));
    ov.clear();
    s.wr(TMR2CN, TSPLIT | TR);  // clears TF2L, starts the high byte
    const uint64_t t1 = s.now();
    s.b.run_for(32);
    EXPECT_EQ(s.rd(TMR2CN) & (TFH | TFL), TFH | TFL);
    EXPECT_EQ(s.rd(TMR2H), 0xE0);
    EXPECT_EQ(ov, (std::vector<Overflow>{{2, true, t0 + 48}, {2, true, t0 + 64}, {2, false, t1 + 32}}));
}

TEST(Timers, ReadingTimer2WhileRunningAt12Clocks) {
    Sled s;  // now = 8; the /12 ticks come at 12, 24, ...
    s.wr(TMR2CN, TR);
    s.b.run_for(4);  // 12
    EXPECT_EQ(s.rd(TMR2L), 1);
    s.b.run_for(11);  // 23
    EXPECT_EQ(s.rd(TMR2L), 1);
    s.b.run_for(1);  // 24
    EXPECT_EQ(s.rd(TMR2L), 2);
    s.b.run_for(12 * 300);
    EXPECT_EQ(s.rd(TMR2L), (2 + 300) & 0xFF);
    EXPECT_EQ(s.rd(TMR2H), (2 + 300) >> 8);
}

TEST(Timers, Timer3AutoReloadInterruptsAt0073AndKeepsTf3h) {
    MachineBench b(assemble(R"(
        ljmp main
        .org 0x0080
    main:
        mov 0xD9,#0x00
        mov 0x8E,#0x40      ; CKCON: T3ML
        mov 0x92,#0x00      ; TMR3RLL
        mov 0x93,#0xFF      ; TMR3RLH: reload 0xFF00
        mov 0x94,#0xFC      ; TMR3L
        mov 0x95,#0xFF      ; TMR3H: 4 ticks
        mov 0xE6,#0x80      ; EIE1: ET3
        mov 0xA8,#0x80      ; EA
        mov 0x91,#0x04      ; TMR3CN: TR3 at cycle 32
    )"));
    ASSERT_EQ(b.run_to(0x009B), StopReason::StopAddress);
    ASSERT_EQ(b.m.cpu().now().n, 32u);
    ASSERT_EQ(b.run_to(0x0073), StopReason::StopAddress);
    EXPECT_EQ(b.m.cpu().now().n, 32u + 4u + 7u);
    EXPECT_EQ(b.m.cpu().read_direct(TMR3CN) & TFH, TFH);
    EXPECT_EQ(b.m.cpu().read_direct(TMR3L), 7);
    EXPECT_EQ(b.m.cpu().irq().count(kTimer3Source), 1u);
}

TEST(Timers, Timer3SplitLowByteInterruptsWithTf3len) {
    Sled s;
    std::vector<Overflow> ov;
    record(s.timers, 3, ov);
    s.wr(EIE1, ET3);
    s.wr(IE, EA);
    s.wr(CKCON, T3ML);
    s.wr(TMR3RLL, 0xC0);  // period 64
    s.wr(TMR3L, 0xC0);
    s.wr(TMR3CN, TSPLIT | TFLEN);
    const uint64_t t0 = s.now();
    s.b.run_for(63);
    EXPECT_EQ(s.cpu().irq().count(kTimer3Source), 0u);
    s.b.run_for(20);
    EXPECT_EQ(s.cpu().irq().count(kTimer3Source), 1u);
    ASSERT_FALSE(ov.empty());
    EXPECT_EQ(ov[0], (Overflow{3, true, t0 + 64}));
    EXPECT_EQ(s.rd(TMR3CN) & (TFH | TFL), TFL);
}

TEST(Timers, AResetStopsTheTimersAndRestartsThePrescaler) {
    Sled s;
    s.wr(TMOD, 0x01);
    s.wr(TCON, TR0);
    s.b.run_for(1);         // cycle 9
    s.wr(0xEF, 0x10);       // RSTSRC.SWRSF: software reset at 9
    EXPECT_EQ(s.rd(TCON), 0);
    s.b.run_for(kSledStart);  // through the LJMP and MOV again: 17
    s.wr(TMOD, 0x01);
    s.wr(TCON, TR0);
    s.b.run_for(3);         // 20
    EXPECT_EQ(s.rd(TL0), 0);
    s.b.run_for(1);         // 21 = reset + 12: the first SYSCLK/12 tick after the reset
    EXPECT_EQ(s.rd(TL0), 1);
}

TEST(Timers8052, Timer2AutoReloadSetsTf2AndVectorsTo002B) {
    MachineBench b(assemble(R"(
        ljmp main
        .org 0x0040
    main:
        mov 0xCA,#0x00      ; RCAP2L
        mov 0xCB,#0xFF      ; RCAP2H
        mov 0xCC,#0xFE      ; TL2
        mov 0xCD,#0xFF      ; TH2
        mov 0xA8,#0xA0      ; EA | ET2
        setb 0xCA           ; TR2 (T2CON.2) at cycle 22
    )"),
                   DeviceKind::Generic8052);
    ASSERT_EQ(b.run_to(0x0051), StopReason::StopAddress);
    ASSERT_EQ(b.m.cpu().now().n, 22u);
    ASSERT_EQ(b.run_to(0x002B), StopReason::StopAddress);
    EXPECT_EQ(b.m.cpu().now().n, 36u + 7u) << "machine-cycle ticks at 24 and 36";
    auto& c = b.m.cpu();
    EXPECT_EQ(c.read_direct(T2CON) & 0x80, 0x80) << "TF2 is not cleared by hardware";
    EXPECT_EQ(c.read_direct(TH2), 0xFF);
    EXPECT_EQ(c.read_direct(TL2), 0x00);
}

TEST(Timers8052, T2exFallingEdgeCapturesIntoRcap2) {
    Sled s(DeviceKind::Generic8052);
    PinBoard board;
    board.ports = s.b.m.find<Ports>();
    s.b.m.set_board(&board);
    s.wr(T2CON, 0x0D);  // EXEN2 | TR2 | CP/RL2 at cycle 8
    s.b.run_for(12 * 100);
    board.set(1, 1, false, s.cpu().now());  // T2EX low
    EXPECT_EQ(s.rd(T2CON) & 0xC0, 0x40) << "EXF2";
    EXPECT_EQ(s.rd(RCAP2L), 100);
    EXPECT_EQ(s.rd(RCAP2H), 0);
    s.b.run_for(12 * 65536);
    EXPECT_EQ(s.rd(T2CON) & 0x80, 0x80) << "TF2 on the 16-bit overflow in capture mode";
}

TEST(Timers8052, BaudRateModeCountsAtHalfSysclkWithoutTf2) {
    Sled s(DeviceKind::Generic8052);
    s.wr(RCAP2H, 0xFF);
    s.wr(RCAP2L, 0xD9);  // 39 counts: 9600 baud from 12 MHz is 12e6 / (32 * 39)
    s.wr(TH2, 0xFF);
    s.wr(TL2, 0xD9);
    s.wr(T2CON, 0x34);  // RCLK | TCLK | TR2
    const auto baud = s.timers->t2_baud_source();
    ASSERT_TRUE(baud);
    EXPECT_EQ(baud->period.n, 39u * 2u);
    s.b.run_for(1000);
    EXPECT_EQ(s.rd(T2CON) & 0x80, 0) << "no TF2 in baud-rate generator mode";
    EXPECT_FALSE(s.timers->t1_baud_source());
}

}  // namespace
}  // namespace iss::test
