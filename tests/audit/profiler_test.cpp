// The function profiler: exact calls, inclusive/exclusive cycles, ISR time apart, the
// deepest stack and its call path, and returns matched by SP through stack tricks.
// Expected cycles come from the opcode table (F41x Table 10.1, FLRT = 0 at reset) or from
// an independent per-PC cycle log, never from the profiler itself.
#include <gtest/gtest.h>

#include <map>

#include "asm.h"
#include "audit/profiler.h"

namespace iss::test {
namespace {

[[maybe_unused]] constexpr uint8_t NOP = 0x00, LJMP = 0x02, LCALL = 0x12, DEC_DIR = 0x15, RET = 0x22, RETI = 0x32,
                  MOV_A_IMM = 0x74, MOV_DIR_IMM = 0x75, MOV_R7_IMM = 0x7F, SJMP = 0x80, ANL_DIR_IMM = 0x53,
                  PUSH = 0xC0, SETB_BIT = 0xD2, DJNZ_R7 = 0xDF, INC_DIR = 0x05;

uint64_t cyc(uint8_t op) { return kOpTable[op].cycles; }
uint64_t taken(uint8_t op) { return kOpTable[op].cycles_taken; }

// Cycles per instruction address and per interrupt vector, as a second opinion.
struct PcCycles : CpuObserver {
    std::vector<uint64_t> by_pc = std::vector<uint64_t>(0x10000, 0);
    Cycles start{0}, vector_at{0};
    bool in_vector = false;
    uint64_t vector_cycles = 0;
    void before_instruction(uint16_t, Cycles now) override {
        if (in_vector) vector_cycles += (now - vector_at).n;
        in_vector = false;
        start = now;
    }
    void after_instruction(uint16_t pc, Cycles now) override { by_pc[pc] += (now - start).n; }
    void on_interrupt(unsigned, uint16_t, Cycles now) override {
        vector_at = now;
        in_vector = true;
    }
    uint64_t range(uint32_t from, uint32_t to) const {
        uint64_t n = 0;
        for (uint32_t a = from; a < to; ++a) n += by_pc[a];
        return n;
    }
};

TEST(Profiler, CallsInclusiveExclusiveAndDeepestPathExact) {
    MachineBench b(assemble(std::string(kWdtOff) + R"(
        mov 0x81,#0x30
        lcall outer
        lcall leaf
done:   sjmp done
        .org 0x0100
outer:  lcall leaf
        nop
        lcall leaf
        ret
        .org 0x0200
leaf:   mov r7,#4
l:      djnz r7,l
        ret
    )"));
    Profiler p(b.m.cpu());
    ASSERT_EQ(b.run_to_self_jump(), StopReason::SelfJump);

    const uint64_t leaf = cyc(MOV_R7_IMM) + 3 * taken(DJNZ_R7) + cyc(DJNZ_R7) + cyc(RET);
    const uint64_t outer_excl = 2 * cyc(LCALL) + cyc(NOP) + cyc(RET);
    auto fo = p.function(0x0100);
    auto fl = p.function(0x0200);
    ASSERT_TRUE(fo && fl);
    EXPECT_EQ(fo->calls, 1u);
    EXPECT_EQ(fo->exclusive, outer_excl);
    EXPECT_EQ(fo->inclusive, outer_excl + 2 * leaf);
    EXPECT_EQ(fl->calls, 3u);
    EXPECT_EQ(fl->inclusive, 3 * leaf);
    EXPECT_EQ(fl->exclusive, 3 * leaf);
    EXPECT_EQ(fl->min, leaf);
    EXPECT_EQ(fl->max, leaf);
    EXPECT_DOUBLE_EQ(fl->mean(), static_cast<double>(leaf));
    EXPECT_EQ(p.top_level_cycles(), cyc(ANL_DIR_IMM) + cyc(MOV_DIR_IMM) + 2 * cyc(LCALL) + cyc(SJMP));
    EXPECT_EQ(p.observed_cycles(), b.m.cpu().now().n);
    EXPECT_EQ(p.max_sp(), 0x34);
    EXPECT_EQ(p.deepest_path(), (std::vector<uint16_t>{0x0100, 0x0200}));
    EXPECT_EQ(p.depth(), 0u);
    EXPECT_EQ(p.unwound_frames(), 0u);

    const auto names = [](uint16_t a) -> std::string { return a == 0x0100 ? "outer" : a == 0x0200 ? "leaf" : ""; };
    const auto j = p.report(names);
    ASSERT_EQ(j["functions"].size(), 2u);
    ASSERT_GT(3 * leaf, outer_excl + 2 * leaf);
    EXPECT_EQ(j["functions"][0]["name"], "leaf") << "sorted by inclusive cycles";
    EXPECT_EQ(j["functions"][0]["calls"], 3);
    EXPECT_EQ(j["functions"][1]["name"], "outer");
    EXPECT_EQ(j["functions"][1]["inclusive"], outer_excl + 2 * leaf);
    EXPECT_EQ(j["max_sp"], 0x34);
    EXPECT_EQ(j["deepest_path"], nlohmann::json({"outer", "leaf"}));
}

TEST(Profiler, InterruptTimeIsShownApart) {
    MachineBench b(assemble(R"(
        ljmp start
        .org 0x000B
        ljmp isr
        .org 0x0100
start:  anl 0xD9,#0xBF
        mov 0x81,#0x40
        mov 0xA8,#0x82      ; IE: EA | ET0
        lcall work
done:   sjmp done
        .org 0x0200
work:   setb 0x8D           ; TF0: a software request
        nop
        nop
        nop
        nop
        nop
        nop
        ret
        .org 0x0300
isr:    nop
        reti
    )"));
    Profiler p(b.m.cpu());
    ASSERT_EQ(b.run_to_self_jump(), StopReason::SelfJump);

    // The vector's hardware LCALL belongs to the ISR, then the LJMP at 0x000B.
    const uint64_t isr = cyc(LCALL) + cyc(LJMP) + cyc(NOP) + cyc(RETI);
    const uint64_t work_own = cyc(SETB_BIT) + 6 * cyc(NOP) + cyc(RET);
    auto w = p.function(0x0200);
    auto i = p.function(0x0300, true);
    ASSERT_TRUE(w && i);
    EXPECT_EQ(i->calls, 1u);
    EXPECT_EQ(i->inclusive, isr);
    EXPECT_EQ(i->exclusive, isr);
    EXPECT_EQ(i->source, 1) << "TIMER0";
    EXPECT_EQ(i->vector, 0x000B);
    EXPECT_EQ(w->inclusive, work_own + isr);
    EXPECT_EQ(w->exclusive, work_own);
    EXPECT_EQ(w->isr_cycles, isr);
    EXPECT_EQ(p.isr_total(), isr);
    EXPECT_EQ(p.isr_count(), 1u);
    EXPECT_EQ(p.max_sp(), 0x44);
    EXPECT_EQ(p.deepest_path(), (std::vector<uint16_t>{0x0200, 0x0300}));
    EXPECT_FALSE(p.function(0x0300, false)) << "an ISR is not a called function";

    const auto j = p.report();
    EXPECT_EQ(j["isr"]["total"], isr);
    ASSERT_EQ(j["isr"]["sources"].size(), 1u);
    EXPECT_EQ(j["isr"]["sources"][0]["source"], "TIMER0");
    EXPECT_EQ(j["isr"]["sources"][0]["name"], "isr:TIMER0");
    EXPECT_EQ(j["deepest_path"], nlohmann::json({"0x0200", "isr:TIMER0"}));
}

TEST(Profiler, ReturnsAreMatchedByStackPointer) {
    MachineBench b(assemble(std::string(kWdtOff) + R"(
        mov 0x81,#0x30
        lcall f             ; f uses RET as a computed jump, then returns
        lcall g             ; g drops its return address and jumps back
back:   lcall h
done:   sjmp done
        .org 0x0100
f:      mov a,#0x10
        push 0xE0
        mov a,#0x01
        push 0xE0
        ret                 ; to 0x0110, still inside f
        .org 0x0110
        nop
        ret
        .org 0x0200
g:      dec 0x81
        dec 0x81
        ljmp back
        .org 0x0300
h:      ret
    )"));
    Profiler p(b.m.cpu());
    ASSERT_EQ(b.run_to_self_jump(), StopReason::SelfJump);

    auto f = p.function(0x0100);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->calls, 1u);
    EXPECT_EQ(f->inclusive, 2 * cyc(MOV_A_IMM) + 2 * cyc(PUSH) + cyc(RET) + cyc(NOP) + cyc(RET));
    EXPECT_FALSE(p.function(0x0110)) << "a RET used as a jump is not a call";
    // g's frame is unwound by the call to h at the same SP: closed at the end of that call.
    auto g = p.function(0x0200);
    ASSERT_TRUE(g);
    EXPECT_EQ(g->calls, 1u);
    EXPECT_EQ(g->inclusive, 2 * cyc(DEC_DIR) + cyc(LJMP) + cyc(LCALL));
    auto h = p.function(0x0300);
    ASSERT_TRUE(h);
    EXPECT_EQ(h->calls, 1u);
    EXPECT_EQ(h->inclusive, cyc(RET));
    EXPECT_EQ(p.unwound_frames(), 1u);
    EXPECT_EQ(p.depth(), 0u);
    EXPECT_EQ(p.deepest_path(), (std::vector<uint16_t>{0x0100})) << "SP 0x34 with the two pushes in f";
    EXPECT_EQ(p.max_sp(), 0x34);
}

TEST(Profiler, ResetClosesOpenFrames) {
    MachineBench b(assemble(R"(
        jb 0x00,second      ; IRAM survives the software reset
        setb 0x00
        anl 0xD9,#0xBF
        mov 0x81,#0x30
        lcall sub
second: sjmp second
        .org 0x0100
sub:    nop
        mov 0xEF,#0x10      ; RSTSRC.SWRSF: software reset
        nop
    )"));
    Profiler p(b.m.cpu());
    ASSERT_EQ(b.run_to_self_jump(), StopReason::SelfJump);
    ASSERT_EQ(b.m.cpu().resets().size(), 1u);
    auto s = p.function(0x0100);
    ASSERT_TRUE(s);
    EXPECT_EQ(s->calls, 1u);
    EXPECT_EQ(s->inclusive, cyc(NOP) + cyc(MOV_DIR_IMM));
    EXPECT_EQ(p.unwound_frames(), 1u);
    EXPECT_EQ(p.depth(), 0u);
}

// SDCC: main calls f() three times, f calls g() twice, g is a leaf with a 10-pass loop
// that stores the SP it runs at; then a Timer 0 interrupt requested by software. The
// program stores its functions' addresses in XDATA. f does work after its second call so
// that SDCC does not turn it into a tail jump.
constexpr const char* kCallTree = R"(
#include <stdint.h>
__sfr __at(0x81) SP;
__sfr __at(0xD9) PCA0MD;
__sbit __at(0x8D) TF0;
__sbit __at(0xA9) ET0;
__sbit __at(0xAF) EA;
__xdata __at(0x0000) volatile uint8_t sp_in_g;
__xdata __at(0x0002) volatile uint16_t addr_main;
__xdata __at(0x0004) volatile uint16_t addr_f;
__xdata __at(0x0006) volatile uint16_t addr_g;
__xdata __at(0x0008) volatile uint16_t addr_isr;
volatile uint8_t sink;
volatile uint8_t ticks;
unsigned char _sdcc_external_startup(void) { PCA0MD &= ~0x40; return 0; }
void g(void) { uint8_t i; for (i = 0; i < 10; ++i) sink += i; sp_in_g = SP; }
void f(void) { g(); g(); ++sink; }
void t0_isr(void) __interrupt(1) { ++ticks; }
void main(void) {
    uint8_t k;
    addr_main = (uint16_t)main; addr_f = (uint16_t)f; addr_g = (uint16_t)g; addr_isr = (uint16_t)t0_isr;
    for (k = 0; k < 3; ++k) f();
    ET0 = 1; EA = 1; TF0 = 1;
    while (!ticks);
    for (;;);
}
)";

uint16_t xword(const Cpu& cpu, uint16_t at) {
    return static_cast<uint16_t>(cpu.xram()[at] | cpu.xram()[at + 1] << 8);
}

TEST(Profiler, SdccCallTreeCountsAndStackDepth) {
    const Image img = compile_c(kCallTree);
    // main is reached by LJMP from SDCC's startup and registered as an entry point; the
    // program reports its address, so a first run learns it.
    uint16_t main_addr = 0;
    {
        MachineBench probe(img);
        ASSERT_EQ(probe.run_to_self_jump(), StopReason::SelfJump);
        main_addr = xword(probe.m.cpu(), 0x0002);
    }
    MachineBench b(img);
    PcCycles log;
    b.m.cpu().add_observer(&log);
    Profiler p(b.m.cpu());
    p.add_entry_point(main_addr);
    ASSERT_EQ(b.run_to_self_jump(), StopReason::SelfJump);
    const Cpu& cpu = b.m.cpu();
    const uint16_t a_main = xword(cpu, 0x0002), a_f = xword(cpu, 0x0004), a_g = xword(cpu, 0x0006),
                   a_isr = xword(cpu, 0x0008);
    // SDCC emits the functions in source order; the ranges below rely on it.
    ASSERT_LT(a_g, a_f);
    ASSERT_LT(a_f, a_isr);
    ASSERT_LT(a_isr, a_main);

    auto f = p.function(a_f), g = p.function(a_g), m = p.function(a_main), i = p.function(a_isr, true);
    ASSERT_TRUE(f && g && m && i);
    EXPECT_EQ(f->calls, 3u);
    EXPECT_EQ(g->calls, 6u);
    EXPECT_EQ(m->calls, 1u);
    EXPECT_EQ(m->open, 1u) << "main never returns";
    EXPECT_EQ(i->calls, 1u);

    // Second opinion from the per-PC log: g's instructions (its RET included) are its
    // inclusive time; f's own instructions (its LCALLs included) are its exclusive time.
    EXPECT_EQ(g->inclusive, log.range(a_g, a_f));
    EXPECT_EQ(g->exclusive, g->inclusive);
    EXPECT_EQ(g->min, g->max) << "every call of g runs the same path";
    EXPECT_EQ(g->min * 6, g->inclusive);
    EXPECT_EQ(f->exclusive, log.range(a_f, a_isr));
    EXPECT_EQ(f->inclusive, f->exclusive + g->inclusive);
    EXPECT_EQ(i->inclusive, log.vector_cycles + log.range(0x000B, 0x000E) + log.range(a_isr, a_main));
    EXPECT_EQ(m->inclusive, m->exclusive + f->inclusive + i->inclusive);
    EXPECT_EQ(m->isr_cycles, i->inclusive);
    EXPECT_EQ(p.isr_total(), i->inclusive);

    // The deepest stack is inside g, at the SP g itself stored.
    EXPECT_EQ(p.max_sp(), cpu.xram()[0x0000]);
    EXPECT_EQ(p.deepest_path(), (std::vector<uint16_t>{a_main, a_f, a_g}));
    const std::map<uint16_t, std::string> sym = {{a_main, "main"}, {a_f, "f"}, {a_g, "g"}, {a_isr, "t0_isr"}};
    const auto names = [&](uint16_t a) -> std::string {
        auto it = sym.find(a);
        return it == sym.end() ? "" : it->second;
    };
    const auto j = p.report(names);
    EXPECT_EQ(j["deepest_path"], nlohmann::json({"main", "f", "g"}));
    EXPECT_EQ(j["functions"][0]["name"], "main");
    EXPECT_EQ(j["isr"]["sources"][0]["name"], "t0_isr");

    std::FILE* out = std::tmpfile();
    p.print_table(out, names);
    std::rewind(out);
    char buf[4096] = {};
    std::fread(buf, 1, sizeof buf - 1, out);
    std::fclose(out);
    EXPECT_NE(std::string(buf).find("main > f > g"), std::string::npos) << buf;
}

}  // namespace
}  // namespace iss::test
