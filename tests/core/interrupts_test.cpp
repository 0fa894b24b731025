// Interrupt controller: priority, nesting, latency (F41x §12.3) and the RETI rule.
// Requests are raised by software setting a flag, which the datasheet allows for every
// source.
#include "cpu_test_util.h"

namespace iss::test {
namespace {

constexpr uint8_t NOP = 0x00, RETI = 0x32;
constexpr uint8_t SETB = 0xD2;
constexpr uint8_t TF0 = 0x8D, IE1 = 0x8B, TI0 = 0x99;

// Fills code with NOPs so that every path runs into known instructions.
void nops(Bench& b, uint16_t from, uint16_t to) {
    for (uint32_t a = from; a < to; ++a) b.cpu.code()[a] = NOP;
}

TEST(Interrupts, MinimumLatencyIsSevenClocksAndFlagIsClearedByHardware) {
    Bench b;
    nops(b, 0, 0x200);
    b.code({SETB, TF0}, 0x0100);
    b.cpu.code()[0x000B] = RETI;
    b.cpu.write_direct(sfr::IE, 0x82);  // EA | ET0
    EXPECT_EQ(b.step(), 2u);            // SETB TF0: the request is raised at t = 2
    EXPECT_EQ(b.cpu.now().n, 2u);
    EXPECT_EQ(b.step(), 1u);            // one NOP runs while the request is recognised
    EXPECT_EQ(b.cpu.pc(), 0x0103);
    EXPECT_EQ(b.step(), 1u);            // the instruction in flight completes: t = 4
    // The next step vectors (LCALL, 5 clocks) and then runs the ISR's first instruction.
    b.cpu.step();
    EXPECT_EQ(b.cpu.now().n, 2u + 7u + 6u);  // vector reached 7 clocks after the request; RETI 6
    EXPECT_EQ(b.cpu.irq().count(1), 1u);
    EXPECT_EQ(b.cpu.read_direct(sfr::TCON) & 0x20, 0) << "TF0 is cleared when the CPU vectors";
    EXPECT_EQ(b.cpu.pc(), 0x0104) << "RETI returns to the instruction after the two NOPs";
}

TEST(Interrupts, VectorPushesReturnAddress) {
    Bench b;
    nops(b, 0, 0x200);
    b.code({SETB, TF0}, 0x0100);
    b.cpu.write_direct(sfr::IE, 0x82);
    for (int i = 0; i < 3; ++i) b.cpu.step();
    b.cpu.code()[0x000B] = NOP;
    b.cpu.step();  // vector + first ISR instruction
    EXPECT_EQ(b.cpu.pc(), 0x000C);
    EXPECT_EQ(b.cpu.sp(), 0x09);
    EXPECT_EQ(b.iram(0x08), 0x04);  // low byte first
    EXPECT_EQ(b.iram(0x09), 0x01);
}

TEST(Interrupts, DisabledOrMaskedRequestsStayPending) {
    Bench b;
    nops(b, 0, 0x200);
    b.code({SETB, TF0}, 0x0100);
    b.cpu.write_direct(sfr::IE, 0x02);  // ET0 without EA
    for (int i = 0; i < 10; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(1), 0u);
    EXPECT_TRUE(b.cpu.read_direct(sfr::TCON) & 0x20) << "the flag stays set while EA = 0";
    b.cpu.write_direct(sfr::IE, 0x82);
    b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(1), 1u);
}

TEST(Interrupts, HigherPriorityWinsAndTiesGoByTableOrder) {
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x0003] = RETI;  // INT0
    b.cpu.code()[0x000B] = RETI;  // TIMER0
    b.cpu.code()[0x0013] = RETI;  // INT1
    b.code({0x75, sfr::TCON, 0x2F}, 0x0100);  // MOV TCON,#0x2F: IE0 | TF0 | IE1 at once, edge-triggered
    b.cpu.write_direct(sfr::IE, 0x87);        // EA, EX0, ET0, EX1
    b.cpu.write_direct(sfr::IP, 0x04);        // INT1 high priority
    for (int i = 0; i < 4; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(2), 1u) << "INT1 (high) first";
    EXPECT_EQ(b.cpu.irq().count(0), 0u);
    for (int i = 0; i < 2; ++i) b.cpu.step();  // one main instruction, then INT0's vector
    EXPECT_EQ(b.cpu.irq().count(0), 1u) << "then INT0, ahead of TIMER0 by table order";
    EXPECT_EQ(b.cpu.irq().count(1), 0u);
}

TEST(Interrupts, HighPriorityPreemptsLowButNotTheReverse) {
    Bench b;
    nops(b, 0, 0x200);
    // TIMER0 ISR (low) raises INT1 (high), which must preempt it.
    b.cpu.code()[0x000B] = SETB;
    b.cpu.code()[0x000C] = IE1;
    b.cpu.code()[0x0014] = RETI;
    b.code({SETB, TF0}, 0x0100);
    b.cpu.write_direct(sfr::TCON, 0x05);  // edge-triggered /INT0, /INT1
    b.cpu.write_direct(sfr::IE, 0x86);    // EA, ET0, EX1
    b.cpu.write_direct(sfr::IP, 0x04);
    for (int i = 0; i < 10 && b.cpu.irq().count(2) == 0; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(1), 1u);
    EXPECT_EQ(b.cpu.irq().count(2), 1u);
    EXPECT_EQ(b.cpu.irq().depth(), 2u) << "nested: high inside low";

    // The reverse: a high ISR raising a low request keeps running to its RETI.
    Bench c;
    nops(c, 0, 0x200);
    c.cpu.code()[0x0013] = SETB;  // INT1 ISR (high) raises TF0 (low)
    c.cpu.code()[0x0014] = TF0;
    c.cpu.code()[0x0015] = NOP;
    c.cpu.code()[0x0016] = NOP;
    c.cpu.code()[0x0017] = RETI;
    c.cpu.code()[0x000B] = RETI;
    c.code({SETB, IE1}, 0x0100);
    c.cpu.write_direct(sfr::TCON, 0x05);
    c.cpu.write_direct(sfr::IE, 0x86);
    c.cpu.write_direct(sfr::IP, 0x04);
    uint16_t last_pc = 0;
    for (int i = 0; i < 20 && c.cpu.irq().count(1) == 0; ++i) {
        last_pc = c.cpu.pc();
        c.cpu.step();
    }
    EXPECT_EQ(c.cpu.irq().count(2), 1u);
    EXPECT_EQ(c.cpu.irq().count(1), 1u) << "the low request is served after RETI";
    EXPECT_EQ(last_pc, 0x0105) << "...and only after one instruction (at 0x0104) back in the main program";
}

TEST(Interrupts, SamePriorityCannotPreempt) {
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x000B] = SETB;  // TIMER0 ISR raises INT1 at the same (low) priority
    b.cpu.code()[0x000C] = IE1;
    b.cpu.code()[0x000F] = RETI;
    b.cpu.code()[0x0013] = RETI;
    b.code({SETB, TF0}, 0x0100);
    b.cpu.write_direct(sfr::TCON, 0x05);
    b.cpu.write_direct(sfr::IE, 0x86);
    for (int i = 0; i < 6; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(2), 0u) << "INT1 waits while TIMER0's ISR runs";
    EXPECT_EQ(b.cpu.irq().depth(), 1u);
    for (int i = 0; i < 6; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(2), 1u);
}

TEST(Interrupts, FlagNotClearedByHardwareReentersAfterOneInstruction) {
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x0023] = RETI;  // UART0 ISR that does not clear TI0
    b.code({SETB, TI0}, 0x0100);
    b.cpu.write_direct(sfr::IE, 0x90);  // EA | ES0
    for (int i = 0; i < 4; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(4), 1u);  // the fourth step vectored and ran the RETI
    EXPECT_TRUE(b.cpu.read_direct(sfr::SCON) & 0x02) << "TI0 is not cleared by hardware";
    const uint16_t back = b.cpu.pc();
    b.cpu.step();  // exactly one main-program instruction
    EXPECT_EQ(b.cpu.pc(), back + 1);
    EXPECT_EQ(b.cpu.irq().count(4), 1u);
    b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(4), 2u) << "re-entered after one instruction";
}

TEST(Interrupts, LevelTriggeredExternalFlagIsNotClearedEdgeTriggeredIs) {
    for (bool edge : {false, true}) {
        Bench b;
        nops(b, 0, 0x200);
        b.cpu.code()[0x0003] = RETI;
        b.code({SETB, 0x89 /* IE0 */}, 0x0100);
        b.cpu.write_direct(sfr::TCON, edge ? 0x01 : 0x00);  // IT0
        b.cpu.write_direct(sfr::IE, 0x81);
        for (int i = 0; i < 4; ++i) b.cpu.step();
        EXPECT_EQ(b.cpu.irq().count(0), 1u);
        EXPECT_EQ((b.cpu.read_direct(sfr::TCON) & 0x02) != 0, !edge) << (edge ? "edge" : "level");
    }
}

TEST(Interrupts, MaximumLatencyAfterRetiFollowedByDiv) {
    // A request raised while RETI starts waits for RETI (6), the one instruction after it
    // (DIV, 8) and the LCALL (5): the datasheet's 19 clocks with its RETI of 5, 20 with
    // Table 10.1's RETI of 6.
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x000B] = 0x75;  // TIMER0 ISR: MOV TCON,#0x0D (raises INT1, low priority)
    b.cpu.code()[0x000C] = sfr::TCON;
    b.cpu.code()[0x000D] = 0x0D;
    b.cpu.code()[0x000E] = RETI;
    b.cpu.code()[0x0013] = NOP;
    b.code({SETB, TF0, NOP, NOP, 0x84 /* DIV AB: where the ISR returns to */}, 0x0100);
    b.cpu.write_direct(sfr::IE, 0x85 | 0x02);
    b.cpu.write_direct(sfr::TCON, 0x05);
    b.cpu.write_direct(sfr::B, 3);
    while (b.cpu.irq().count(1) == 0) b.cpu.step();
    // That step vectored and ran MOV TCON: INT1 is requested as RETI starts.
    const uint64_t raised = b.cpu.now().n;
    while (b.cpu.irq().count(2) == 0) b.cpu.step();
    // The step that vectored also ran the ISR's first instruction (NOP, 1 clock).
    EXPECT_EQ(b.cpu.now().n - 1 - raised, 6u + 8u + 5u);
}

TEST(Interrupts, ReservedSourcesUseRequestLines) {
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x005B] = RETI;  // PCA0
    b.code({NOP}, 0x0100);
    b.cpu.write_direct(sfr::EIE1, 0x10);
    b.cpu.write_direct(sfr::IE, 0x80);
    b.cpu.irq().set_line(11, true);
    for (int i = 0; i < 4; ++i) b.cpu.step();
    EXPECT_EQ(b.cpu.irq().count(11), 1u);
    EXPECT_EQ(b.cpu.irq().sources()[11].vector, 0x005B);
}

TEST(Interrupts, F411HasSeventeenVectors8052HasSix) {
    Bench f;
    EXPECT_EQ(f.cpu.irq().sources().size(), 17u);
    for (unsigned i = 0; i < 17; ++i) EXPECT_EQ(f.cpu.irq().sources()[i].vector, 8 * i + 3);
    Bench g(DeviceKind::Generic8052);
    EXPECT_EQ(g.cpu.irq().sources().size(), 6u);
    // 8052 Timer 2: TF2 (T2CON.7) vectors to 0x002B and is not cleared by hardware.
    nops(g, 0, 0x200);
    g.cpu.code()[0x002B] = RETI;
    g.code({SETB, 0xCF}, 0x0100);
    g.cpu.write_direct(sfr::IE, 0xA0);
    for (int i = 0; i < 4; ++i) g.cpu.step();
    EXPECT_EQ(g.cpu.irq().count(5), 1u);
    EXPECT_EQ(g.cpu.pc(), 0x0104) << "the vector step ran the RETI at 0x002B";
    EXPECT_TRUE(g.cpu.read_direct(0xC8) & 0x80);
}

// In a run (not stepped), a vector made at the interrupt controller's own event, with an
// ISR that is only a RETI: the RETI's hold is for the boundary after it, so a request
// raised later has the minimum latency again (the core's look after that RETI).
TEST(Interrupts, RetiAsTheFirstIsrInstructionHoldsOnlyTheNextBoundary) {
    Bench b;
    nops(b, 0, 0x200);
    b.cpu.code()[0x000B] = RETI;
    b.code({SETB, TF0, NOP, NOP, NOP, NOP, SETB, TF0}, 0x0100);
    b.cpu.write_direct(sfr::IE, 0x82);
    // One run (a new run looks at its first boundary anyway): SETB, NOP, NOP, (the vector
    // at 4) RETI to 0x0104 at 15; NOP, NOP, SETB TF0 (raised at 19), NOP, NOP, then the
    // vector at 21 and its RETI.
    Cpu::Limits l;
    l.max_instructions = 10;
    b.cpu.run(l);
    EXPECT_EQ(b.cpu.irq().count(1), 2u);
    EXPECT_EQ(b.cpu.now().n, 19u + 7u + 6u);
    EXPECT_EQ(b.cpu.pc(), 0x010A);
}

// Cpu::settle (what a debugger calls after each step): the boundary's due interrupt
// vectors without an instruction, at the time the uninterrupted run vectors.
TEST(Interrupts, SettleVectorsTheDueInterruptAtTheSameTimeAsARun) {
    Bench b;
    nops(b, 0, 0x200);
    b.code({SETB, TF0}, 0x0100);
    b.cpu.code()[0x000B] = RETI;
    b.cpu.write_direct(sfr::IE, 0x82);
    for (int i = 0; i < 3; ++i) {
        b.cpu.step();
        if (i < 2) {
            b.cpu.settle();
            EXPECT_EQ(b.cpu.irq().count(1), 0u) << "not yet recognised after step " << i;
        }
    }
    EXPECT_EQ(b.cpu.pc(), 0x0104);
    EXPECT_EQ(b.cpu.now().n, 4u);
    b.cpu.settle();
    EXPECT_EQ(b.cpu.pc(), 0x000B) << "the next instruction that runs is the ISR's";
    EXPECT_EQ(b.cpu.now().n, 2u + 7u) << "vectored 7 clocks after the request, as in run()";
    EXPECT_EQ(b.cpu.irq().count(1), 1u);
    b.cpu.settle();
    EXPECT_EQ(b.cpu.pc(), 0x000B) << "a second settle at the same boundary does nothing";
    EXPECT_EQ(b.cpu.now().n, 9u);
    b.cpu.step();  // RETI
    EXPECT_EQ(b.cpu.pc(), 0x0104);
    EXPECT_EQ(b.cpu.now().n, 2u + 7u + 6u) << "the same clock as MinimumLatencyIsSevenClocks...";
}

// Stepping with settle and running straight through give the same clocks, vectors and
// PCs, with a request raised again inside the ISR (the RETI rule: one instruction runs
// before the next vector, also when settle made the vector).
TEST(Interrupts, SteppingWithSettleMatchesAPlainRun) {
    auto program = [](Bench& b) {
        nops(b, 0, 0x200);
        b.cpu.code()[0x000B] = SETB;  // the ISR raises TF0 again, twice, then returns
        b.cpu.code()[0x000C] = TF0;
        b.cpu.code()[0x000D] = RETI;
        b.code({SETB, TF0}, 0x0100);
        b.cpu.write_direct(sfr::IE, 0x82);
    };
    Bench a, s;
    program(a);
    program(s);
    for (int i = 0; i < 40; ++i) {
        s.cpu.step();
        s.cpu.settle();
    }
    Cpu::Limits l;
    l.max_instructions = s.cpu.instructions();
    a.cpu.run(l);
    a.cpu.settle();
    EXPECT_EQ(a.cpu.now().n, s.cpu.now().n);
    EXPECT_EQ(a.cpu.pc(), s.cpu.pc());
    EXPECT_EQ(a.cpu.irq().count(1), s.cpu.irq().count(1));
    EXPECT_GE(s.cpu.irq().count(1), 5u) << "the ISR re-entered after each RETI and one instruction";
}

}  // namespace
}  // namespace iss::test
