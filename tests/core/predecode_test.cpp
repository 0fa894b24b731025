// The run loop's predecoded next-PC table (Cpu::next_pc): an entry made for one opcode
// must never serve another. Code changes through code(), load_code and (on the F411) the
// flash controller, none of which tells the core: the entry is remade when the byte it
// was made for differs from the byte fetched.
#include "cpu_test_util.h"

namespace iss::test {
namespace {

constexpr uint8_t INC_A = 0x04, MOV_A_IMM = 0x74, LJMP = 0x02, NOP = 0x00, MOV_DIR_IMM = 0x75;

TEST(Predecode, CodeWrittenThroughTheSpanIsDecodedAfresh) {
    Bench b;
    b.code({INC_A, NOP, NOP}, 0x0100);
    EXPECT_EQ(b.step(), 1u);  // INC A: 1 byte, 1 clock
    EXPECT_EQ(b.cpu.pc(), 0x0101);
    EXPECT_EQ(b.cpu.a(), 1);

    // The same address, now a 2-byte instruction.
    b.cpu.code()[0x0100] = MOV_A_IMM;
    b.cpu.code()[0x0101] = 0x5A;
    b.cpu.set_pc(0x0100);
    EXPECT_EQ(b.step(), 2u);  // MOV A,#data: 2 bytes, 2 clocks
    EXPECT_EQ(b.cpu.pc(), 0x0102);
    EXPECT_EQ(b.cpu.a(), 0x5A);

    // Then a 3-byte jump, then back to the 1-byte INC A.
    b.cpu.code()[0x0100] = LJMP;
    b.cpu.code()[0x0101] = 0x02;
    b.cpu.code()[0x0102] = 0x00;
    b.cpu.set_pc(0x0100);
    EXPECT_EQ(b.step(), 5u);  // LJMP: 5 clocks (FLRT = 0)
    EXPECT_EQ(b.cpu.pc(), 0x0200);
    b.cpu.code()[0x0100] = INC_A;
    b.cpu.set_pc(0x0100);
    EXPECT_EQ(b.step(), 1u);
    EXPECT_EQ(b.cpu.pc(), 0x0101);
    EXPECT_EQ(b.cpu.a(), 0x5B);
}

TEST(Predecode, CodeReloadedIsDecodedAfresh) {
    Bench b;
    b.code({MOV_DIR_IMM, 0x30, 0x11}, 0x0040);
    EXPECT_EQ(b.step(), 3u);  // MOV direct,#data: 3 bytes, 3 clocks
    EXPECT_EQ(b.cpu.pc(), 0x0043);
    EXPECT_EQ(b.iram(0x30), 0x11);
    b.code({INC_A}, 0x0040);
    EXPECT_EQ(b.step(), 1u);
    EXPECT_EQ(b.cpu.pc(), 0x0041);
    EXPECT_EQ(b.iram(0x30), 0x11) << "the old instruction's operands are not run";
    EXPECT_EQ(b.cpu.a(), 1);
}

// A run (not single steps) over code that changes between runs: the same loop, limits
// through run().
TEST(Predecode, RunOverChangedCodeCountsTheNewInstructions) {
    Bench b;
    std::vector<uint8_t> nops(0x100, NOP);
    b.cpu.load_code(nops, 0);
    b.cpu.set_pc(0);
    Cpu::Limits l;
    l.max_instructions = 0x80;
    EXPECT_EQ(b.cpu.run(l), StopReason::MaxInstructions);
    EXPECT_EQ(b.cpu.pc(), 0x0080);
    EXPECT_EQ(b.cpu.now().n, 0x80u);
    // Every second byte becomes MOV A,#data (2 bytes): 0x40 instructions cover 0x80 bytes.
    for (unsigned a = 0; a < 0x80; a += 2) b.cpu.code()[a] = MOV_A_IMM;
    b.cpu.set_pc(0);
    l.max_instructions = b.cpu.instructions() + 0x40;
    EXPECT_EQ(b.cpu.run(l), StopReason::MaxInstructions);
    EXPECT_EQ(b.cpu.pc(), 0x0080);
    EXPECT_EQ(b.cpu.now().n, 0x80u + 0x40u * 2u);
}

// The 64 KiB code space wraps: the instruction at 0xFFFF is followed by 0x0000 (a
// device whose flash ends at 0xFFFF, so no flash error).
TEST(Predecode, AddressAfterTheLastByteWraps) {
    Bench b(DeviceKind::Generic8052);
    b.code({NOP}, 0xFFFF);
    b.step();
    EXPECT_EQ(b.cpu.pc(), 0x0000);
    b.cpu.code()[0xFFFF] = MOV_A_IMM;
    b.cpu.code()[0x0000] = 0x33;
    b.cpu.set_pc(0xFFFF);
    b.step();
    EXPECT_EQ(b.cpu.pc(), 0x0001);
    EXPECT_EQ(b.cpu.a(), 0x33);
}

}  // namespace
}  // namespace iss::test
