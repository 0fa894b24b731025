// The CIP-51 core: registers, the four address spaces (code, direct, indirect, XDATA),
// the executor and its cycle accounting. Peripherals are reached only through the SFR
// bus, the scheduler and the interrupt controller.
#pragma once

#include <array>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "core/cycles.h"
#include "core/device.h"
#include "core/interrupts.h"
#include "core/opcodes.h"
#include "core/scheduler.h"
#include "core/sfr_bus.h"

namespace iss {

enum class TimingMode : uint8_t {
    Cip51,    // F41x Table 10.1, PFEN = 1, plus the FLRT model below
    Classic,  // Intel MCS-51: 12 clocks per machine cycle (what ucsim counts)
};

// The F41x datasheet gives no cycle table for FLRT = 1 (SYSCLK > 25 MHz): each 2-byte
// flash read then takes 2 clocks instead of 1, and "when a code branch occurs, the
// processor may be stalled for up to two clock cycles" (DS §13). Our model, to be
// calibrated on hardware:
//  - every change of flow (taken branch, jump, call, return, interrupt vector) costs
//    kDefaultFlrtFlowPenalty extra clocks with FLRT = 1: the refetch of the target's first
//    2-byte word takes 2 clocks instead of the 1 already in Table 10.1;
//  - MOVC costs 4 (Table 10.1 minimum) + 1 when the byte read is at an odd address (the
//    second byte of a 2-byte flash word must be latched) + kDefaultFlrtMovcPenalty with
//    FLRT = 1 (its own read strobe takes one more clock, and the refetch of the next
//    instruction one more), which spans exactly the datasheet's "4 to 7".
inline constexpr uint8_t kDefaultFlrtFlowPenalty = 1;
inline constexpr uint8_t kDefaultFlrtMovcPenalty = 2;
inline constexpr uint8_t kMovcOddAddressPenalty = 1;

struct CpuOptions {
    TimingMode timing = TimingMode::Cip51;
    uint8_t flrt_flow_penalty = kDefaultFlrtFlowPenalty;
    uint8_t flrt_movc_penalty = kDefaultFlrtMovcPenalty;
    int32_t simif_addr = -1;  // XDATA address of the ucsim-style simulator interface
};

enum class StopReason : uint8_t {
    None,
    MaxCycles,
    MaxInstructions,
    StopAddress,
    SelfJump,
    SimifStop,
    SimifRead,
    ResetLoop,
    Halted,  // PCON idle or stop with nothing that can ever wake the core
};
const char* to_string(StopReason r);

enum class ResetCause : uint8_t { PowerOn, Pin, Software, Watchdog, FlashError, MissingClock, Comparator0, SmaRTClock };
const char* to_string(ResetCause c);

struct ResetRecord {
    ResetCause cause;
    Cycles at;
    uint16_t pc;     // the PC when the reset happened
    uint32_t addr;   // for flash errors: the offending address
};

// The data spaces the core reports accesses to (the SFRs are the bus's business).
enum class RamSpace : uint8_t { Iram, Xram };

// A data-memory byte an instruction (or an interrupt vector's push) read or wrote, as the
// core's own access functions make it: register banks, direct and indirect IRAM, bit
// bytes (a bit write is a write only), the stack, MOVX (not the simif address, not the
// flash writes of PSCTL.PSWE = 1).
struct DataAccess {
    RamSpace space;
    bool write;
    bool interrupt;  // a vector's push of the return address
    uint16_t addr;   // XRAM addresses are taken modulo the XRAM size, as the core does
    uint16_t pc;     // the instruction's address (for a vector: the return address)
    Cycles at;       // the instruction's (or the vector's) start
};

// A call, return or watched jump, told after the instruction ran.
struct FlowEvent {
    Flow kind;          // Call, Ret, Reti or Jump
    uint16_t pc;        // the instruction
    uint16_t target;    // the PC after it
    uint8_t sp_before;
    uint8_t sp_after;
    Cycles start, end;  // the instruction's start and end
};

// SP after an instruction left the observers' window, or was loaded by a direct write
// (MOV SP,...), or a push wrapped past 0xFF.
struct StackEvent {
    uint8_t sp;
    bool loaded;       // the instruction wrote SP as a direct address
    bool wrapped;      // a push went from 0xFF to 0x00
    bool interrupt;    // (wrapped) by a vector's push
    uint8_t sp_before; // (wrapped) SP at the start of the instruction or vector
    uint16_t pc;       // (wrapped) the instruction, or the vector's return address
    Cycles at;         // end of the instruction; (wrapped) its start
};

// Observers cost nothing when none is attached (the core runs a second instantiation of
// its loop). What each one is told is what it asks for in interests():
//  - Instructions: before_instruction/after_instruction around every instruction (two
//    virtual calls each: for traces and tests, not for audits that must run fast);
//  - Flow: calls, returns and watched jumps (on_flow), and on_stack when SP leaves
//    stack_window() or is loaded;
//  - Accesses: on_access for the bytes this observer watches (Cpu::watch).
// Interrupt vectors and resets are told to every observer.
class CpuObserver {
public:
    enum Interest : unsigned { kInstructions = 1, kFlow = 2, kAccesses = 4 };
    virtual ~CpuObserver() = default;
    virtual unsigned interests() const { return kInstructions; }
    virtual void before_instruction(uint16_t /*pc*/, Cycles /*now*/) {}
    virtual void after_instruction(uint16_t /*pc*/, Cycles /*now*/) {}
    virtual void on_interrupt(unsigned /*source*/, uint16_t /*vector*/, Cycles /*now*/) {}
    virtual void on_reset(const ResetRecord&) {}
    virtual void on_flow(const FlowEvent&) {}
    virtual void on_stack(const StackEvent&) {}
    virtual void on_access(const DataAccess&) {}
    // The first instruction after this observer was attached starts (any interest).
    virtual void on_first_instruction(Cycles /*now*/) {}
    // Tell on_stack when SP < lo or SP > hi after an instruction (asked again after
    // every event this observer is told).
    struct StackWindow {
        int lo = 0, hi = 0xFF;
    };
    virtual StackWindow stack_window() const { return {}; }
};

// Per-instruction-address counts and cycles, filled by the observed loop (no callback):
// the flat profile under the function profile.
struct PcProfile {
    std::vector<uint64_t> count = std::vector<uint64_t>(0x10000, 0);
    std::vector<uint64_t> cycles = std::vector<uint64_t>(0x10000, 0);
};

// Told after every reset, once the SFR backing store holds the reset values.
class ResetListener {
public:
    virtual ~ResetListener() = default;
    virtual void on_reset(ResetCause cause) = 0;
};

// Hook for MOVX writes that do not go to XRAM (flash writes with PSCTL.PSWE = 1).
class XdataWriteHook {
public:
    virtual ~XdataWriteHook() = default;
    // Returns true when the write was consumed.
    virtual bool xdata_write(uint16_t addr, uint8_t value) = 0;
};

class Cpu : public SfrDevice {
public:
    explicit Cpu(const DeviceConfig& dev, CpuOptions opt = {});
    Cpu(const Cpu&) = delete;
    Cpu& operator=(const Cpu&) = delete;

    const DeviceConfig& device() const { return dev_; }
    const CpuOptions& options() const { return opt_; }

    // Memory.
    std::span<uint8_t> code() { return code_; }
    std::span<const uint8_t> code() const { return code_; }
    std::span<uint8_t> iram() { return iram_; }
    std::span<const uint8_t> iram() const { return iram_; }
    std::span<uint8_t> xram() { return xram_; }
    std::span<const uint8_t> xram() const { return xram_; }
    void load_code(std::span<const uint8_t> bytes, uint32_t base = 0);

    SfrBus& sfr_bus() { return bus_; }
    const SfrBus& sfr_bus() const { return bus_; }
    Scheduler& scheduler() { return sched_; }
    InterruptController& irq() { return *irq_; }
    const InterruptController& irq() const { return *irq_; }

    void power_on_reset();
    // A device reset: SFRs to reset values, PC 0, IRAM kept; RSTSRC gets the cause.
    void reset(ResetCause cause, uint32_t addr = 0);
    const std::vector<ResetRecord>& resets() const { return resets_; }

    // Registers.
    uint16_t pc() const { return pc_; }
    void set_pc(uint16_t pc) { pc_ = pc; }
    uint8_t a() const { return regs()[0x60]; }
    uint8_t b() const { return regs()[0x70]; }
    uint8_t sp() const { return regs()[0x01]; }
    uint8_t psw() const;  // with P computed from A
    uint16_t dptr() const { return static_cast<uint16_t>(regs()[0x03] << 8 | regs()[0x02]); }
    uint8_t r(unsigned n) const { return iram_[(regs()[0x50] & 0x18) + n]; }
    void set_a(uint8_t v) { regs()[0x60] = v; }
    void set_psw(uint8_t v) { regs()[0x50] = v; }

    // Time.
    Cycles now() const { return now_; }
    uint64_t instructions() const { return instructions_; }

    // Execution. run() executes until a stop condition; limits are absolute counts.
    struct Limits {
        Cycles max_cycles = kNever;
        uint64_t max_instructions = UINT64_MAX;
        int32_t stop_at = -1;
        bool stop_on_self_jump = false;
        uint32_t max_resets = 16;
    };
    StopReason run(const Limits& limits);
    // One instruction (or one interrupt vector followed by nothing): for tests.
    void step();
    // Settles the instruction boundary the CPU stopped at, as the next instruction's start
    // would: the events due by now run, and a serviceable interrupt vectors (its first
    // instruction then runs before the next look, as in run()). A debugger calls it after
    // each step so that the PC it shows, and its breakpoints, are the next instruction
    // that really runs: ucsim's order. Cycle counts are those of an uninterrupted run.
    void settle();

    void add_observer(CpuObserver* o);
    // Accesses to (space, addr) reach o->on_access while its read/write flag is set here
    // (an observer with the kAccesses interest; at most kMaxAccessObservers of them).
    static constexpr unsigned kMaxAccessObservers = 4;
    void watch(const CpuObserver* o, RamSpace space, uint16_t addr, bool read, bool write);
    void watch_all(const CpuObserver* o, RamSpace space, bool read, bool write);
    // Jumps (LJMP, AJMP, SJMP, JMP @A+DPTR) landing on `target` become flow events.
    void watch_jump(uint16_t target);
    // The observed loop adds every instruction to *p (nullptr: off).
    void set_pc_profile(PcProfile* p) { pc_profile_ = p; }
    // Of the instruction being executed (or last executed). instruction_start() and the two
    // below are kept by the observed loop only.
    uint16_t instruction_pc() const { return inst_pc_; }
    Cycles instruction_start() const { return inst_start_; }
    Cycles last_instruction_end() const { return last_end_; }
    void add_reset_listener(ResetListener* l) { reset_listeners_.push_back(l); }
    // The CPU does nothing for `c` cycles (flash write/erase); time and peripherals go on.
    void stall(Cycles c) { now_ += c; }
    // Hook for code-space reads by MOVC (flash security checks); returns false to refuse.
    void set_movc_guard(std::function<bool(uint16_t pc, uint16_t addr)> g) { movc_guard_ = std::move(g); }
    void set_xdata_hook(XdataWriteHook* h) { xdata_hook_ = h; }
    void set_flrt(bool on) { flrt_ = on; update_penalties(); }
    // SYSCLK stopped: a missing-clock reset when RSTSRC.MCDRSF enables the detector,
    // otherwise the core can never run again.
    void halt_clock();
    // Nothing can ever wake the core again (SUSPEND with no wake-up source): the run stops.
    void halt() { request_stop(StopReason::Halted); }
    bool flrt() const { return flrt_; }

    // Output of the simulator interface ('p' writes).
    const std::string& simif_output() const { return simif_out_; }
    void set_simif_echo(bool echo) { simif_echo_ = echo; }
    StopReason pending_stop() const { return stop_; }
    uint32_t flash_error_addr() const { return flash_error_addr_; }
    uint8_t pcon_mode() const { return pcon_mode_; }

    // Direct-address access as an instruction would do it (for tools and tests).
    uint8_t read_direct(uint8_t addr) {
        Hot h = hot();
        return rd_direct<false>(h, addr);
    }
    void write_direct(uint8_t addr, uint8_t v) {
        Hot h = hot();
        wr_direct<false>(h, addr, v);
    }

    // SfrDevice: the core's own SFRs with behaviour (PSW, PCON, RSTSRC, FLSCL).
    uint8_t sfr_read(uint8_t addr, bool rmw) override;
    void sfr_write(uint8_t addr, uint8_t value) override;

private:
    // The run loop keeps the hot state (PC, time, instruction count) in locals: stores
    // through uint8_t pointers (IRAM, SFRs, XRAM) may alias any member, so members would
    // be reloaded after every byte store. The members are written back (sync_out) before
    // every out-of-line call that may look at them (devices, observers, the scheduler) and
    // read again (sync_in) after it, which may have changed them (reset, stall).
    // pre: the predecoded table (see pre_hit).
    struct Hot {
        uint16_t pc;
        uint64_t now;
        uint64_t count;
        uint32_t* pre;
    };
    Hot hot() { return {pc_, now_.n, instructions_, next_pc_.get()}; }
    void sync_out(const Hot& h) { pc_ = h.pc; now_.n = h.now; instructions_ = h.count; }
    void sync_in(Hot& h) { h = hot(); }
    template <class F> [[gnu::always_inline]] decltype(auto) outline(Hot& h, F&& f) {
        sync_out(h);
        if constexpr (std::is_void_v<decltype(f())>) {
            f();
            sync_in(h);
        } else {
            auto v = f();
            sync_in(h);
            return v;
        }
    }
    // A, B, PSW, SP, DPTR live in the SFR backing store (a member array: addressed
    // relative to `this`, no pointer to reload).
    uint8_t* regs() { return bus_.storage(); }
    const uint8_t* regs() const { return bus_.storage(); }

    template <bool Observed> StopReason loop(const Limits& limits);
    template <bool Observed, bool Checked> [[gnu::noinline]] StopReason checked_loop(const Limits& limits);
    template <bool Observed> [[gnu::always_inline]] inline void execute(Hot& h, const uint8_t* code);
    template <bool Observed> [[gnu::always_inline]] inline void observed_step(Hot& h, const uint8_t* code);
    bool service(const Limits& limits);
    void after_observed(uint8_t op, uint16_t pc, uint8_t sp_before, size_t resets_before);
    void update_stack_window();
    void report_access(RamSpace s, bool write, uint16_t addr, uint8_t hit);
    void report_wrap();
    void vector_interrupt(unsigned source);
    void flash_error(uint32_t addr);
    void request_stop(StopReason r) { stop_ = r; sched_.poke(); }
    void update_penalties();
    void apply_reset_values();

    // Operand helpers. The data-memory ones report to watching observers in the observed
    // instantiation only (Observed = false compiles to the plain access).
    static constexpr uint8_t kWatchRead = 0x0F, kWatchWrite = 0xF0;  // a bit per access observer
    template <bool O> void note_iram(bool write, uint8_t addr) {
        if constexpr (O) {
            const uint8_t hit = iram_watch_[addr] & (write ? kWatchWrite : kWatchRead);
            if (hit) [[unlikely]] report_access(RamSpace::Iram, write, addr, hit);
        }
    }
    template <bool O> uint8_t rd_iram(uint8_t addr) { note_iram<O>(false, addr); return iram_[addr]; }
    template <bool O> void wr_iram(uint8_t addr, uint8_t v) { note_iram<O>(true, addr); iram_[addr] = v; }
    uint8_t fetch8(uint16_t at) const { return code_[at]; }
    // The predecoded table: for each code address the address after its instruction,
    // (0x100 | opcode) << 16 | next PC. One load on the run loop's critical path (pc ->
    // next pc) instead of two (the opcode, then its length). An entry holds the opcode it
    // was made for and is remade when the fetched byte differs (code changes through flash
    // writes, load_code and code(): no invalidation to forget); 0 is no entry. Addresses
    // above fetch_fast_limit_ never get one: their fetch checks the end of flash.
    static constexpr bool pre_hit(uint32_t e, uint8_t op) { return (e >> 16) == (0x100u | op); }
    uint32_t make_next_pc(uint16_t pc, uint8_t op);
    uint8_t rn_addr(unsigned n) const { return static_cast<uint8_t>((regs()[0x50] & 0x18) + n); }
    // The SFR fast path: plain registers inline, the owning device (or the unclaimed
    // record, or a watched register's callback) out of line with the hot state synced.
    [[gnu::always_inline]] uint8_t rd_sfr(Hot& h, uint8_t addr, bool rmw) {
        if (bus_.plain_read(addr)) [[likely]] return bus_.reg(addr);
        return outline(h, [&] { return bus_.slow_read(addr, rmw); });
    }
    [[gnu::always_inline]] void wr_sfr(Hot& h, uint8_t addr, uint8_t v) {
        if (bus_.plain_write(addr)) [[likely]] {
            bus_.reg(addr) = v;
            return;
        }
        outline(h, [&] { bus_.slow_write(addr, v); });
    }
    template <bool O> uint8_t rd_direct(Hot& h, uint8_t addr) { return addr < 0x80 ? rd_iram<O>(addr) : rd_sfr(h, addr, false); }
    template <bool O> uint8_t rd_direct_rmw(Hot& h, uint8_t addr) { return addr < 0x80 ? rd_iram<O>(addr) : rd_sfr(h, addr, true); }
    template <bool O> void wr_direct(Hot& h, uint8_t addr, uint8_t v) {
        if (addr < 0x80) {
            wr_iram<O>(addr, v);
        } else {
            if constexpr (O) sp_loaded_ |= addr == sfr::SP;
            wr_sfr(h, addr, v);
        }
    }
    template <bool O> [[gnu::always_inline]] bool rd_bit(Hot& h, uint8_t bit, bool rmw);
    template <bool O> [[gnu::always_inline]] void wr_bit(Hot& h, uint8_t bit, bool v);
    uint8_t& acc() { return regs()[0x60]; }
    uint8_t& pswr() { return regs()[0x50]; }
    void set_cy(bool c) { regs()[0x50] = static_cast<uint8_t>((regs()[0x50] & 0x7F) | (c << 7)); }
    bool cy() const { return regs()[0x50] & 0x80; }
    template <bool O> void push(uint8_t v) {
        if constexpr (O) if (regs()[0x01] == 0xFF) [[unlikely]] report_wrap();
        wr_iram<O>(++regs()[0x01], v);
    }
    template <bool O> uint8_t pop() { return rd_iram<O>(regs()[0x01]--); }
    template <bool O> [[gnu::always_inline]] uint8_t movx_read(uint16_t addr);
    template <bool O> [[gnu::always_inline]] void movx_write(Hot& h, uint16_t addr, uint8_t v);
    template <bool O> [[gnu::always_inline]] uint16_t ri_xaddr(unsigned i);
    [[gnu::always_inline]] void add(uint8_t v, bool carry_in);
    [[gnu::always_inline]] void subb(uint8_t v);
    void jump(Hot& h, uint16_t target, uint16_t self) {
        h.pc = target;
        h.now += flow_penalty_;
        if (target == self && stop_on_self_jump_) [[unlikely]] request_stop(StopReason::SelfJump);
    }
    void branch(Hot& h, bool taken, uint16_t target, uint8_t op) {
        if (taken) {
            h.pc = target;
            h.now += taken_extra_[op] + flow_penalty_;
        }
    }
    void charge(uint32_t c) { now_.n += c; }

    const DeviceConfig& dev_;
    CpuOptions opt_;
    SfrBus bus_;
    Scheduler sched_;
    Cycles now_{0};
    std::unique_ptr<InterruptController> irq_;
    std::vector<uint8_t> code_;
    // See pre_hit. From calloc: the kernel's zero pages, faulted in only where code runs
    // (a 256 KiB memset per Cpu cost a short run 0.9 ms of start-up).
    struct FreeDeleter {
        void operator()(uint32_t* p) const { std::free(p); }
    };
    std::unique_ptr<uint32_t[], FreeDeleter> next_pc_{static_cast<uint32_t*>(std::calloc(0x10000, sizeof(uint32_t)))};
    std::array<uint8_t, 256> iram_{};
    std::vector<uint8_t> xram_;
    std::vector<uint8_t> xram_watch_;  // access observers' read/write bits per XRAM byte
    uint16_t xram_mask_;
    uint32_t flash_last_;
    uint16_t fetch_fast_limit_;  // instructions starting at or below this never leave flash
    // The --max-cycles limit as a scheduler event (service() then sees it).
    struct NoOpEvent : SchedulerClient {
        void on_event(Cycles) override {}
    } limit_event_;
    Scheduler::Id limit_id_ = 0;
    uint16_t pc_ = 0;
    uint16_t inst_pc_ = 0;  // address of the instruction being executed
    uint64_t instructions_ = 0;
    // The instruction count after the first instruction of an ISR vectored on the
    // interrupt controller's event (service()); a RETI there looks at the next boundary.
    uint64_t look_after_ = UINT64_MAX;

    std::array<uint8_t, 256> cyc_{};
    std::array<uint8_t, 256> taken_extra_{};
    uint8_t flow_penalty_ = 0;
    uint8_t movc_penalty_ = 0;
    bool flrt_ = false;

    StopReason stop_ = StopReason::None;
    int32_t stop_at_ = -1;
    bool stop_on_self_jump_ = false;
    uint8_t pcon_mode_ = 0;        // 1 idle, 2 stop
    uint8_t rstsrc_flags_ = 0;     // what RSTSRC reads
    uint8_t rstsrc_enables_ = 0;   // what RSTSRC read-modify-write reads
    uint32_t flash_error_addr_ = 0;
    std::vector<ResetRecord> resets_;

    enum class SimifState : uint8_t { Idle, PutChar };
    SimifState simif_state_ = SimifState::Idle;
    std::string simif_out_;
    bool simif_echo_ = false;

    std::vector<CpuObserver*> observers_;  // all: told of vectors and resets
    std::vector<CpuObserver*> instr_observers_;
    std::vector<CpuObserver*> flow_observers_;
    std::array<CpuObserver*, kMaxAccessObservers> access_observers_{};
    unsigned n_access_observers_ = 0;
    // Observed-loop state.
    std::array<uint8_t, 256> iram_watch_{};
    std::vector<bool> jump_watch_;  // 64 Ki flags, empty when none
    PcProfile* pc_profile_ = nullptr;
    Cycles inst_start_{0};
    Cycles last_end_{0};
    std::vector<CpuObserver*> starting_;  // told on_first_instruction at the next one
    uint8_t inst_sp_ = 0;
    bool sp_loaded_ = false;
    bool in_vector_ = false;   // the vector's pushes are being made
    uint8_t vector_sp_ = 0;    // SP before them
    int sp_lo_ = 0, sp_hi_ = 0xFF;
    std::vector<ResetListener*> reset_listeners_;
    std::function<bool(uint16_t, uint16_t)> movc_guard_;
    XdataWriteHook* xdata_hook_ = nullptr;
};

}  // namespace iss
