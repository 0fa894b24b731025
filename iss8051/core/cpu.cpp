#include "core/cpu.h"

#include <algorithm>
#include <cstdio>
#include <new>
#include <stdexcept>

namespace iss {

const char* to_string(StopReason r) {
    switch (r) {
    case StopReason::None: return "none";
    case StopReason::MaxCycles: return "max_cycles";
    case StopReason::MaxInstructions: return "max_instructions";
    case StopReason::StopAddress: return "stop_address";
    case StopReason::SelfJump: return "self_jump";
    case StopReason::SimifStop: return "simif_stop";
    case StopReason::SimifRead: return "simif_read";
    case StopReason::ResetLoop: return "reset_loop";
    case StopReason::Halted: return "halted";
    }
    return "?";
}

const char* to_string(ResetCause c) {
    switch (c) {
    case ResetCause::PowerOn: return "power_on";
    case ResetCause::Pin: return "pin";
    case ResetCause::Software: return "software";
    case ResetCause::Watchdog: return "watchdog";
    case ResetCause::FlashError: return "flash_error";
    case ResetCause::MissingClock: return "missing_clock";
    case ResetCause::Comparator0: return "comparator0";
    case ResetCause::SmaRTClock: return "smartclock";
    }
    return "?";
}

Cpu::Cpu(const DeviceConfig& dev, CpuOptions opt)
    : dev_(dev), opt_(opt), code_(0x10000, 0xFF), xram_(dev.xram_size, 0), xram_watch_(dev.xram_size, 0),
      xram_mask_(static_cast<uint16_t>(dev.xram_size - 1)), flash_last_(dev.flash_last),
      fetch_fast_limit_(static_cast<uint16_t>(dev.flash_last >= 0xFFFF ? 0xFFFF : dev.flash_last - 2)) {
    if (!next_pc_) throw std::bad_alloc();
    // The core implements ACC, B, SP, DPTR as plain storage and PSW, PCON (and on the F41x
    // EMI0CN, RSTSRC, FLSCL) with behaviour. Every other SFR stays unclaimed until a
    // peripheral registers for it: such accesses still store the value but are counted
    // and reported with the PC.
    for (uint8_t a : {sfr::ACC, sfr::B, sfr::SP, sfr::DPL, sfr::DPH}) bus_.claim_plain(a);
    bus_.claim(sfr::PSW, this);
    bus_.claim(sfr::PCON, this);
    if (dev_.has_rstsrc)
        for (uint8_t a : {sfr::RSTSRC, sfr::FLSCL}) bus_.claim(a, this);
    if (dev_.xram_page_emi0cn) bus_.claim(sfr::EMI0CN, this);
    for (uint8_t a : dev_.reserved_sfrs) bus_.mark_reserved(a);
    bus_.set_pc_source(&inst_pc_);
    irq_ = std::make_unique<InterruptController>(dev_, bus_, sched_, now_);
    limit_id_ = sched_.add(&limit_event_);
    bus_.set_write_callback([this](uint8_t) { irq_->reevaluate(); });

    for (unsigned op = 0; op < 256; ++op) {
        const auto& e = kOpTable[op];
        if (opt_.timing == TimingMode::Cip51) {
            cyc_[op] = e.cycles;
            taken_extra_[op] = static_cast<uint8_t>(e.cycles_taken - e.cycles);
        } else {
            cyc_[op] = static_cast<uint8_t>(e.classic * kClassicClocksPerCycle);
            taken_extra_[op] = 0;
        }
    }
    power_on_reset();
}

void Cpu::update_penalties() {
    const bool cip = opt_.timing == TimingMode::Cip51;
    flow_penalty_ = cip && flrt_ ? opt_.flrt_flow_penalty : 0;
    movc_penalty_ = cip && flrt_ ? opt_.flrt_movc_penalty : 0;
}

uint32_t Cpu::make_next_pc(uint16_t pc, uint8_t op) {
    const uint32_t e = (0x100u | op) << 16 | static_cast<uint16_t>(pc + kOpLength[op]);
    if (pc <= fetch_fast_limit_) next_pc_[pc] = e;
    return e;
}

void Cpu::load_code(std::span<const uint8_t> bytes, uint32_t base) {
    std::copy(bytes.begin(), bytes.end(), code_.begin() + base);
}

void Cpu::apply_reset_values() {
    for (const auto& d : dev_.sfrs) bus_.reg(d.addr) = d.reset;
    pc_ = 0;
    pcon_mode_ = 0;
    flrt_ = false;
    update_penalties();
    simif_state_ = SimifState::Idle;
    irq_->reset();
}

void Cpu::power_on_reset() {
    iram_.fill(0);
    std::fill(xram_.begin(), xram_.end(), 0);
    rstsrc_enables_ = rstsrc::PORSF;  // the VDD monitor is a reset source after power-on
    rstsrc_flags_ = rstsrc::PORSF;
    apply_reset_values();
    for (auto* l : reset_listeners_) l->on_reset(ResetCause::PowerOn);
}

void Cpu::reset(ResetCause cause, uint32_t addr) {
    resets_.push_back({cause, now_, inst_pc_, addr});
    for (auto* o : observers_) o->on_reset(resets_.back());
    uint8_t flag = 0;
    switch (cause) {
    case ResetCause::PowerOn:
        power_on_reset();
        sp_loaded_ = false;
        if (!flow_observers_.empty()) update_stack_window();
        return;
    case ResetCause::Pin: flag = rstsrc::PINRSF; break;
    case ResetCause::Software: flag = rstsrc::SWRSF; break;
    case ResetCause::Watchdog: flag = rstsrc::WDTRSF; break;
    case ResetCause::FlashError: flag = rstsrc::FERROR; break;
    case ResetCause::MissingClock: flag = rstsrc::MCDRSF; break;
    case ResetCause::Comparator0: flag = rstsrc::C0RSEF; break;  // reads as the cause (DS p.133)
    case ResetCause::SmaRTClock: flag = rstsrc::RTC0RE; break;   // alarm or oscillator fail (DS §15.8)
    }
    // Enables survive every reset but power-on; the flags read back name this reset only.
    rstsrc_flags_ = flag;
    apply_reset_values();
    for (auto* l : reset_listeners_) l->on_reset(cause);
    sp_loaded_ = false;
    if (!flow_observers_.empty()) update_stack_window();
    sched_.poke();
}

uint8_t Cpu::psw() const {
    const uint8_t p = static_cast<uint8_t>(__builtin_parity(regs()[0x60]));
    return static_cast<uint8_t>((regs()[0x50] & ~psw::P) | p);
}

uint8_t Cpu::sfr_read(uint8_t addr, bool rmw) {
    switch (addr) {
    case sfr::PSW: return psw();
    case sfr::PCON: return bus_.reg(addr) & 0xFC;  // IDLE and STOP read 0
    case sfr::RSTSRC: return rmw ? rstsrc_enables_ : rstsrc_flags_;
    case sfr::EMI0CN: return bus_.reg(addr) & 0x07;
    default: return bus_.reg(addr);
    }
}

void Cpu::sfr_write(uint8_t addr, uint8_t value) {
    switch (addr) {
    case sfr::PSW: bus_.reg(addr) = value; break;  // P is recomputed on every read
    case sfr::PCON:
        bus_.reg(addr) = value & 0xFC;
        if (value & 0x02) {
            // STOP stops the internal oscillator: only a reset ends it, the missing-clock
            // detector's when it is enabled (DS §10.3; at once, as halt_clock does, not
            // after its ~100 us); else the core sleeps until another reset (comparator 0).
            pcon_mode_ = 2;
            sched_.poke();
            if (rstsrc_enables_ & rstsrc::MCDRSF) reset(ResetCause::MissingClock);
        } else if (value & 0x01) {
            pcon_mode_ = 1;
            sched_.poke();
        }
        break;
    case sfr::RSTSRC:
        // Writable bits are the reset-source enables; SWRSF = 1 forces a software reset.
        rstsrc_enables_ = value & (rstsrc::PORSF | rstsrc::MCDRSF | rstsrc::C0RSEF | rstsrc::RTC0RE);
        if (value & rstsrc::SWRSF) reset(ResetCause::Software);
        break;
    case sfr::FLSCL:
        bus_.reg(addr) = value;
        set_flrt(value & 0x10);
        break;
    case sfr::EMI0CN: bus_.reg(addr) = value & 0x07; break;
    default: bus_.reg(addr) = value; break;
    }
}

template <bool O>
inline bool Cpu::rd_bit(Hot& h, uint8_t bit, bool rmw) {
    if (bit < 0x80) return (rd_iram<O>(static_cast<uint8_t>(0x20 + (bit >> 3))) >> (bit & 7)) & 1;
    return (rd_sfr(h, bit & 0xF8, rmw) >> (bit & 7)) & 1;
}

template <bool O>
inline void Cpu::wr_bit(Hot& h, uint8_t bit, bool v) {
    const uint8_t mask = static_cast<uint8_t>(1u << (bit & 7));
    if (bit < 0x80) {
        // Reported as a write only: the bit replaces whatever was there.
        const uint8_t at = static_cast<uint8_t>(0x20 + (bit >> 3));
        const uint8_t byte = iram_[at];
        wr_iram<O>(at, static_cast<uint8_t>(v ? (byte | mask) : (byte & ~mask)));
        return;
    }
    const uint8_t addr = bit & 0xF8;
    const uint8_t old = rd_sfr(h, addr, true);  // bit writes read the latch
    wr_sfr(h, addr, static_cast<uint8_t>(v ? (old | mask) : (old & ~mask)));
}

template <bool O>
inline uint16_t Cpu::ri_xaddr(unsigned i) {
    const uint8_t lo = rd_iram<O>(rn_addr(i));
    if (dev_.xram_page_emi0cn) return static_cast<uint16_t>((bus_.reg(sfr::EMI0CN) & dev_.xram_page_mask) << 8 | lo);
    return static_cast<uint16_t>(bus_.reg(sfr::P2) << 8 | lo);
}

template <bool O>
inline uint8_t Cpu::movx_read(uint16_t addr) {
    if (static_cast<int32_t>(addr) == opt_.simif_addr) [[unlikely]] {
        request_stop(StopReason::SimifRead);
        return 0;
    }
    const uint16_t at = addr & xram_mask_;
    if constexpr (O) {
        const uint8_t hit = xram_watch_[at] & kWatchRead;
        if (hit) [[unlikely]] report_access(RamSpace::Xram, false, at, hit);
    }
    return xram_[at];
}

template <bool O>
inline void Cpu::movx_write(Hot& h, uint16_t addr, uint8_t v) {
    if (xdata_hook_ && outline(h, [&] { return xdata_hook_->xdata_write(addr, v); })) return;
    if (static_cast<int32_t>(addr) == opt_.simif_addr) [[unlikely]] {
        if (simif_state_ == SimifState::PutChar) {
            simif_out_.push_back(static_cast<char>(v));
            if (simif_echo_) std::fputc(v, stdout);
            simif_state_ = SimifState::Idle;
        } else if (v == 'p') {
            simif_state_ = SimifState::PutChar;
        } else if (v == 's') {
            request_stop(StopReason::SimifStop);
        }
        return;
    }
    const uint16_t at = addr & xram_mask_;
    if constexpr (O) {
        const uint8_t hit = xram_watch_[at] & kWatchWrite;
        if (hit) [[unlikely]] report_access(RamSpace::Xram, true, at, hit);
    }
    xram_[at] = v;
}

inline void Cpu::add(uint8_t v, bool carry_in) {
    const uint8_t a = acc();
    const unsigned c = carry_in ? 1 : 0;
    const unsigned sum = a + v + c;
    const bool cy = sum > 0xFF;
    const bool ac = ((a & 0x0F) + (v & 0x0F) + c) > 0x0F;
    const bool ov = (~(a ^ v) & (a ^ sum) & 0x80) != 0;
    acc() = static_cast<uint8_t>(sum);
    pswr() = static_cast<uint8_t>((pswr() & ~(psw::CY | psw::AC | psw::OV)) | (cy ? psw::CY : 0) |
                                  (ac ? psw::AC : 0) | (ov ? psw::OV : 0));
}

inline void Cpu::subb(uint8_t v) {
    const uint8_t a = acc();
    const unsigned c = cy() ? 1 : 0;
    const int diff = a - v - static_cast<int>(c);
    const bool cy_out = diff < 0;
    const bool ac = static_cast<int>(a & 0x0F) - static_cast<int>(v & 0x0F) - static_cast<int>(c) < 0;
    const uint8_t r = static_cast<uint8_t>(diff);
    const bool ov = ((a ^ v) & (a ^ r) & 0x80) != 0;
    acc() = r;
    pswr() = static_cast<uint8_t>((pswr() & ~(psw::CY | psw::AC | psw::OV)) | (cy_out ? psw::CY : 0) |
                                  (ac ? psw::AC : 0) | (ov ? psw::OV : 0));
}

void Cpu::halt_clock() {
    if (rstsrc_enables_ & rstsrc::MCDRSF) reset(ResetCause::MissingClock);
    else request_stop(StopReason::Halted);
}

void Cpu::flash_error(uint32_t addr) {
    flash_error_addr_ = addr;
    reset(ResetCause::FlashError, addr);
}

void Cpu::vector_interrupt(unsigned source) {
    const uint16_t vec = irq_->acknowledge(source);
    if (observers_.empty()) {
        push<false>(static_cast<uint8_t>(pc_));
        push<false>(static_cast<uint8_t>(pc_ >> 8));
    } else {
        in_vector_ = true;
        vector_sp_ = regs()[0x01];
        push<true>(static_cast<uint8_t>(pc_));
        push<true>(static_cast<uint8_t>(pc_ >> 8));
        in_vector_ = false;
    }
    pcon_mode_ = pcon_mode_ == 1 ? 0 : pcon_mode_;  // an interrupt ends idle
    for (auto* o : observers_) o->on_interrupt(source, vec, now_);
    if (!flow_observers_.empty()) update_stack_window();
    pc_ = vec;
    charge(cyc_[0x12] + flow_penalty_);  // the vector is an LCALL
}

void Cpu::add_observer(CpuObserver* o) {
    observers_.push_back(o);
    const unsigned what = o->interests();
    if (what & CpuObserver::kInstructions) instr_observers_.push_back(o);
    if (what & CpuObserver::kFlow) flow_observers_.push_back(o);
    if (what & CpuObserver::kAccesses) {
        if (n_access_observers_ == kMaxAccessObservers) throw std::logic_error("Cpu: too many access observers");
        access_observers_[n_access_observers_++] = o;
    }
    starting_.push_back(o);
    update_stack_window();
}

void Cpu::watch(const CpuObserver* o, RamSpace space, uint16_t addr, bool read, bool write) {
    for (unsigned i = 0; i < n_access_observers_; ++i) {
        if (access_observers_[i] != o) continue;
        const uint8_t r = static_cast<uint8_t>(1u << i), w = static_cast<uint8_t>(0x10u << i);
        uint8_t& f = space == RamSpace::Iram ? iram_watch_[addr & 0xFF] : xram_watch_[addr & xram_mask_];
        f = static_cast<uint8_t>((f & ~(r | w)) | (read ? r : 0) | (write ? w : 0));
        return;
    }
    throw std::logic_error("Cpu::watch: not an access observer of this Cpu");
}

void Cpu::watch_all(const CpuObserver* o, RamSpace space, bool read, bool write) {
    const size_t n = space == RamSpace::Iram ? iram_watch_.size() : xram_watch_.size();
    for (size_t a = 0; a < n; ++a) watch(o, space, static_cast<uint16_t>(a), read, write);
}

void Cpu::watch_jump(uint16_t target) {
    if (jump_watch_.empty()) jump_watch_.assign(0x10000, false);
    jump_watch_[target] = true;
}

void Cpu::report_access(RamSpace space, bool write, uint16_t addr, uint8_t hit) {
    const DataAccess a = in_vector_ ? DataAccess{space, write, true, addr, pc_, now_}
                                    : DataAccess{space, write, false, addr, inst_pc_, inst_start_};
    if (write) hit = static_cast<uint8_t>(hit >> 4);
    for (unsigned i = 0; hit; ++i, hit >>= 1)
        if (hit & 1) access_observers_[i]->on_access(a);
}

void Cpu::report_wrap() {
    StackEvent e{};
    e.sp = regs()[0x01];
    e.wrapped = true;
    e.interrupt = in_vector_;
    e.sp_before = in_vector_ ? vector_sp_ : inst_sp_;
    e.pc = in_vector_ ? pc_ : inst_pc_;
    e.at = in_vector_ ? now_ : inst_start_;
    for (auto* o : flow_observers_) o->on_stack(e);
}

void Cpu::update_stack_window() {
    int lo = 0, hi = 0xFF;
    for (const auto* o : flow_observers_) {
        const auto w = o->stack_window();
        lo = std::max(lo, w.lo);
        hi = std::min(hi, w.hi);
    }
    sp_lo_ = lo;
    sp_hi_ = hi;
}

// After an instruction of the observed loop: the flat profile, then calls, returns and
// watched jumps, then the stack window.
void Cpu::after_observed(uint8_t op, uint16_t pc, uint8_t sp_before, size_t resets_before) {
    last_end_ = now_;
    if (pc_profile_) {
        ++pc_profile_->count[pc];
        pc_profile_->cycles[pc] += (now_ - inst_start_).n;
    }
    if (flow_observers_.empty()) return;
    bool changed = false;
    const Flow f = kOpTable[op].flow;
    // An instruction that reset the core has no flow: the reset closed everything.
    if ((f == Flow::Call || f == Flow::Ret || f == Flow::Reti ||
         (f == Flow::Jump && !jump_watch_.empty() && jump_watch_[pc_])) &&
        resets_.size() == resets_before) {
        const FlowEvent e{f, pc, pc_, sp_before, regs()[0x01], inst_start_, now_};
        for (auto* o : flow_observers_) o->on_flow(e);
        changed = true;
    }
    const uint8_t sp = regs()[0x01];
    if (sp_loaded_ || sp < sp_lo_ || sp > sp_hi_) {
        StackEvent e{};
        e.sp = sp;
        e.loaded = sp_loaded_;
        e.at = now_;
        sp_loaded_ = false;
        for (auto* o : flow_observers_) o->on_stack(e);
        changed = true;
    }
    if (changed) update_stack_window();
}

// Called when now >= the scheduler's next time, or when something poked it.
// Returns true when the run must stop.
bool Cpu::service(const Limits& limits) {
    bool look = false;
    for (;;) {
        sched_.run_due(now_);
        look = irq_->take_look();
        if (stop_ != StopReason::None) return true;
        if (now_ >= limits.max_cycles) {
            stop_ = StopReason::MaxCycles;
            return true;
        }
        if (resets_.size() > limits.max_resets) {
            stop_ = StopReason::ResetLoop;
            return true;
        }
        if (pcon_mode_ == 0) break;
        // Idle (or stop): nothing executes, time jumps to the next event. Idle ends with
        // an interrupt; with nothing scheduled the core can never wake.
        if (pcon_mode_ == 1 && irq_->ready(now_) >= 0) break;
        Cycles next = sched_.next_except(limit_id_);
        if (next == kNever) {
            stop_ = StopReason::Halted;
            return true;
        }
        if (next > limits.max_cycles) next = limits.max_cycles;
        if (next > now_) now_ = next;
    }
    if (irq_->consume_hold()) {
        sched_.poke();  // look again after the one instruction
        return false;
    }
    const int src = irq_->ready(now_);
    if (src >= 0) {
        vector_interrupt(static_cast<unsigned>(src));
        // The controller's event found the request (look): it used to poke the scheduler,
        // so the boundary after the ISR's first instruction was a look too. Nothing is
        // due there that would not be looked at anyway, but a look consumes a RETI hold:
        // a RETI as that first instruction pokes instead (look_after_).
        if (look) look_after_ = instructions_ + 1;
    } else if (look) {
        sched_.poke();  // a serviceable request not taken here: look at every boundary
    }
    return false;
}

StopReason Cpu::run(const Limits& limits) {
    sched_.schedule(limit_id_, limits.max_cycles);
    stop_ = StopReason::None;
    stop_at_ = limits.stop_at;
    stop_on_self_jump_ = limits.stop_on_self_jump;
    sched_.poke();
    return observers_.empty() ? loop<false>(limits) : loop<true>(limits);
}

template <bool Observed>
StopReason Cpu::loop(const Limits& limits) {
    // A run to a cycle limit or a stop request (the runner's): the cycle limit is a
    // scheduler event, so one comparison per instruction covers everything. Each form is
    // its own function with one loop: with both loops (and two copies of the switch) in
    // one function GCC kept the time on the stack.
    if (limits.max_instructions == UINT64_MAX && stop_at_ < 0) return checked_loop<Observed, false>(limits);
    return checked_loop<Observed, true>(limits);
}

template <bool Observed, bool Checked>
StopReason Cpu::checked_loop(const Limits& limits) {
    // The hot state lives in locals (see Hot); the one event check per instruction is
    // against the scheduler's next deadline, which also holds the interrupt controller's
    // next serviceable request, the cycle limit and every stop request (poke). Checked:
    // the instruction limit and the stop address too.
    Hot h = hot();
    const uint8_t* const code = code_.data();
    for (;;) {
        if constexpr (Checked) {
            if (h.count >= limits.max_instructions) [[unlikely]] {
                sync_out(h);
                return stop_ = StopReason::MaxInstructions;
            }
        }
        if (h.now >= sched_.next().n) [[unlikely]] {
            sync_out(h);
            const bool stop = service(limits);
            sync_in(h);
            if (stop) return stop_;
        }
        if constexpr (Checked) {
            if (static_cast<int32_t>(h.pc) == stop_at_) [[unlikely]] {
                sync_out(h);
                return stop_ = StopReason::StopAddress;
            }
        }
        if constexpr (Observed) observed_step<true>(h, code);
        else execute<false>(h, code);
    }
}

template <bool Observed>
void Cpu::observed_step(Hot& h, const uint8_t* code) {
    static_assert(Observed);
    sync_out(h);
    const uint16_t pc = pc_;
    const uint8_t op = code[pc];
    const uint8_t sp = regs()[0x01];
    const size_t resets = resets_.size();
    inst_start_ = now_;
    inst_pc_ = pc;
    inst_sp_ = sp;
    if (!starting_.empty()) [[unlikely]] {
        for (auto* o : starting_) o->on_first_instruction(now_);
        starting_.clear();
    }
    for (auto* o : instr_observers_) o->before_instruction(pc, now_);
    sync_in(h);
    execute<true>(h, code);
    sync_out(h);
    after_observed(op, pc, sp, resets);
    for (auto* o : instr_observers_) o->after_instruction(pc, now_);
    sync_in(h);
}

void Cpu::settle() {
    sched_.run_due(now_);
    if (irq_->take_look()) sched_.poke();
    if (pcon_mode_ == 2 || irq_->holding()) return;
    const int src = irq_->ready(now_);
    if (src < 0) return;
    vector_interrupt(static_cast<unsigned>(src));
    irq_->hold_once();
}

void Cpu::step() {
    Limits l;
    l.max_instructions = instructions_ + 1;
    sched_.cancel(limit_id_);
    stop_ = StopReason::None;
    stop_at_ = -1;
    sched_.poke();
    if (observers_.empty()) loop<false>(l);
    else loop<true>(l);
}

template <bool O>
void Cpu::execute(Hot& h, const uint8_t* code) {
    const uint16_t pc = h.pc;
    const uint8_t op = code[pc];
    inst_pc_ = pc;
    uint32_t e = h.pre[pc];
    if (!pre_hit(e, op)) [[unlikely]] {
        // Near the end of flash (no table entry there): an instruction any byte of which
        // lies above the last flash byte is a Flash Error reset (RSTSRC.FERROR).
        if (pc > fetch_fast_limit_ && pc + kOpLength[op] - 1u > flash_last_) {
            outline(h, [&] { flash_error(pc > flash_last_ ? pc : flash_last_ + 1); });
            return;
        }
        e = make_next_pc(pc, op);
    }
    h.pc = static_cast<uint16_t>(e);
    h.now += cyc_[op];
    ++h.count;
    const uint16_t next = h.pc;
    if constexpr (O) sync_out(h);  // observers reached from inside see the members
    // Operand bytes and relative targets are read where a case uses them (the compiler
    // would otherwise compute all four for every instruction).
#define b1 code[static_cast<uint16_t>(pc + 1)]
#define b2 code[static_cast<uint16_t>(pc + 2)]
#define rel1 static_cast<uint16_t>(next + static_cast<int8_t>(b1))
#define rel2 static_cast<uint16_t>(next + static_cast<int8_t>(b2))

// Rn and @Ri through the reporting accessors: RI reads the pointer register once.
#define RN_ADDR rn_addr(op & 7)
#define RD_RN rd_iram<O>(RN_ADDR)
#define WR_RN(v) wr_iram<O>(RN_ADDR, static_cast<uint8_t>(v))
#define RI rd_iram<O>(rn_addr(op & 1))
    switch (op) {
    // --- 0x00-0x0F
    case 0x00: case 0xA5: break;  // NOP; 0xA5 performs the same function (DS p.98)
    case 0x01: case 0x21: case 0x41: case 0x61: case 0x81: case 0xA1: case 0xC1: case 0xE1:
        jump(h, static_cast<uint16_t>((h.pc & 0xF800) | ((op & 0xE0) << 3) | b1), pc);  // AJMP
        break;
    case 0x02: jump(h, static_cast<uint16_t>(b1 << 8 | b2), pc); break;  // LJMP
    case 0x03: acc() = static_cast<uint8_t>(acc() >> 1 | acc() << 7); break;  // RR A
    case 0x04: ++acc(); break;
    case 0x05: wr_direct<O>(h, b1, static_cast<uint8_t>(rd_direct_rmw<O>(h, b1) + 1)); break;
    case 0x06: case 0x07: { const uint8_t at = RI; wr_iram<O>(at, static_cast<uint8_t>(rd_iram<O>(at) + 1)); break; }
    case 0x08: case 0x09: case 0x0A: case 0x0B: case 0x0C: case 0x0D: case 0x0E: case 0x0F: WR_RN(RD_RN + 1); break;
    // --- 0x10-0x1F
    case 0x10: {  // JBC bit,rel
        const bool set = rd_bit<O>(h, b1, true);
        if (set) wr_bit<O>(h, b1, false);
        branch(h, set, rel2, op);
        break;
    }
    case 0x11: case 0x31: case 0x51: case 0x71: case 0x91: case 0xB1: case 0xD1: case 0xF1:  // ACALL
        push<O>(static_cast<uint8_t>(h.pc));
        push<O>(static_cast<uint8_t>(h.pc >> 8));
        h.pc = static_cast<uint16_t>((h.pc & 0xF800) | ((op & 0xE0) << 3) | b1);
        h.now += (flow_penalty_);
        break;
    case 0x12:  // LCALL
        push<O>(static_cast<uint8_t>(h.pc));
        push<O>(static_cast<uint8_t>(h.pc >> 8));
        h.pc = static_cast<uint16_t>(b1 << 8 | b2);
        h.now += (flow_penalty_);
        break;
    case 0x13: {  // RRC A
        const bool c = acc() & 1;
        acc() = static_cast<uint8_t>(acc() >> 1 | (cy() ? 0x80 : 0));
        set_cy(c);
        break;
    }
    case 0x14: --acc(); break;
    case 0x15: wr_direct<O>(h, b1, static_cast<uint8_t>(rd_direct_rmw<O>(h, b1) - 1)); break;
    case 0x16: case 0x17: { const uint8_t at = RI; wr_iram<O>(at, static_cast<uint8_t>(rd_iram<O>(at) - 1)); break; }
    case 0x18: case 0x19: case 0x1A: case 0x1B: case 0x1C: case 0x1D: case 0x1E: case 0x1F: WR_RN(RD_RN - 1); break;
    // --- 0x20-0x2F
    case 0x20: branch(h, rd_bit<O>(h, b1, false), rel2, op); break;  // JB
    case 0x22: {  // RET
        const uint8_t hi = pop<O>();
        const uint8_t lo = pop<O>();
        h.pc = static_cast<uint16_t>(hi << 8 | lo);
        h.now += (flow_penalty_);
        break;
    }
    case 0x23: acc() = static_cast<uint8_t>(acc() << 1 | acc() >> 7); break;  // RL A
    case 0x24: add(b1, false); break;
    case 0x25: add(rd_direct<O>(h, b1), false); break;
    case 0x26: case 0x27: add(rd_iram<O>(RI), false); break;
    case 0x28: case 0x29: case 0x2A: case 0x2B: case 0x2C: case 0x2D: case 0x2E: case 0x2F: add(RD_RN, false); break;
    // --- 0x30-0x3F
    case 0x30: branch(h, !rd_bit<O>(h, b1, false), rel2, op); break;  // JNB
    case 0x32: {  // RETI
        const uint8_t hi = pop<O>();
        const uint8_t lo = pop<O>();
        h.pc = static_cast<uint16_t>(hi << 8 | lo);
        h.now += (flow_penalty_);
        outline(h, [&] {
            irq_->on_reti();
            if (instructions_ == look_after_) sched_.poke();  // see service()
        });
        break;
    }
    case 0x33: {  // RLC A
        const bool c = acc() & 0x80;
        acc() = static_cast<uint8_t>(acc() << 1 | (cy() ? 1 : 0));
        set_cy(c);
        break;
    }
    case 0x34: add(b1, cy()); break;
    case 0x35: add(rd_direct<O>(h, b1), cy()); break;
    case 0x36: case 0x37: add(rd_iram<O>(RI), cy()); break;
    case 0x38: case 0x39: case 0x3A: case 0x3B: case 0x3C: case 0x3D: case 0x3E: case 0x3F: add(RD_RN, cy()); break;
    // --- 0x40-0x4F
    case 0x40: branch(h, cy(), rel1, op); break;  // JC
    case 0x42: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) | acc()); break;
    case 0x43: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) | b2); break;
    case 0x44: acc() |= b1; break;
    case 0x45: acc() |= rd_direct<O>(h, b1); break;
    case 0x46: case 0x47: acc() |= rd_iram<O>(RI); break;
    case 0x48: case 0x49: case 0x4A: case 0x4B: case 0x4C: case 0x4D: case 0x4E: case 0x4F: acc() |= RD_RN; break;
    // --- 0x50-0x5F
    case 0x50: branch(h, !cy(), rel1, op); break;  // JNC
    case 0x52: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) & acc()); break;
    case 0x53: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) & b2); break;
    case 0x54: acc() &= b1; break;
    case 0x55: acc() &= rd_direct<O>(h, b1); break;
    case 0x56: case 0x57: acc() &= rd_iram<O>(RI); break;
    case 0x58: case 0x59: case 0x5A: case 0x5B: case 0x5C: case 0x5D: case 0x5E: case 0x5F: acc() &= RD_RN; break;
    // --- 0x60-0x6F
    case 0x60: branch(h, acc() == 0, rel1, op); break;  // JZ
    case 0x62: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) ^ acc()); break;
    case 0x63: wr_direct<O>(h, b1, rd_direct_rmw<O>(h, b1) ^ b2); break;
    case 0x64: acc() ^= b1; break;
    case 0x65: acc() ^= rd_direct<O>(h, b1); break;
    case 0x66: case 0x67: acc() ^= rd_iram<O>(RI); break;
    case 0x68: case 0x69: case 0x6A: case 0x6B: case 0x6C: case 0x6D: case 0x6E: case 0x6F: acc() ^= RD_RN; break;
    // --- 0x70-0x7F
    case 0x70: branch(h, acc() != 0, rel1, op); break;  // JNZ
    case 0x72: if (rd_bit<O>(h, b1, false)) set_cy(true); break;  // ORL C,bit
    case 0x73: jump(h, static_cast<uint16_t>(acc() + dptr()), pc); break;  // JMP @A+DPTR
    case 0x74: acc() = b1; break;
    case 0x75: wr_direct<O>(h, b1, b2); break;
    case 0x76: case 0x77: wr_iram<O>(RI, b1); break;
    case 0x78: case 0x79: case 0x7A: case 0x7B: case 0x7C: case 0x7D: case 0x7E: case 0x7F: WR_RN(b1); break;
    // --- 0x80-0x8F
    case 0x80: jump(h, rel1, pc); break;  // SJMP
    case 0x82: if (!rd_bit<O>(h, b1, false)) set_cy(false); break;  // ANL C,bit
    case 0x83: case 0x93: {  // MOVC A,@A+PC / MOVC A,@A+DPTR
        const uint16_t at = static_cast<uint16_t>(acc() + (op == 0x83 ? h.pc : dptr()));
        if (at > flash_last_ || (movc_guard_ && !outline(h, [&] { return movc_guard_(inst_pc_, at); }))) [[unlikely]] {
            outline(h, [&] { flash_error(at); });
            break;
        }
        acc() = code[at];
        if (opt_.timing == TimingMode::Cip51) h.now += ((at & 1 ? kMovcOddAddressPenalty : 0) + movc_penalty_);
        break;
    }
    case 0x84: {  // DIV AB
        const uint8_t a = acc(), bb = regs()[0x70];
        pswr() &= static_cast<uint8_t>(~(psw::CY | psw::OV));
        if (bb == 0) {
            pswr() |= psw::OV;  // A and B are left as they were
        } else {
            acc() = static_cast<uint8_t>(a / bb);
            regs()[0x70] = static_cast<uint8_t>(a % bb);
        }
        break;
    }
    case 0x85: wr_direct<O>(h, b2, rd_direct<O>(h, b1)); break;  // MOV direct(dst=b2),direct(src=b1)
    case 0x86: case 0x87: wr_direct<O>(h, b1, rd_iram<O>(RI)); break;
    case 0x88: case 0x89: case 0x8A: case 0x8B: case 0x8C: case 0x8D: case 0x8E: case 0x8F: wr_direct<O>(h, b1, RD_RN); break;
    // --- 0x90-0x9F
    case 0x90: regs()[0x03] = b1; regs()[0x02] = b2; break;  // MOV DPTR,#data16
    case 0x92: wr_bit<O>(h, b1, cy()); break;
    case 0x94: subb(b1); break;
    case 0x95: subb(rd_direct<O>(h, b1)); break;
    case 0x96: case 0x97: subb(rd_iram<O>(RI)); break;
    case 0x98: case 0x99: case 0x9A: case 0x9B: case 0x9C: case 0x9D: case 0x9E: case 0x9F: subb(RD_RN); break;
    // --- 0xA0-0xAF
    case 0xA0: if (!rd_bit<O>(h, b1, false)) set_cy(true); break;  // ORL C,/bit
    case 0xA2: set_cy(rd_bit<O>(h, b1, false)); break;
    case 0xA3: if (++regs()[0x02] == 0) ++regs()[0x03]; break;  // INC DPTR
    case 0xA4: {  // MUL AB
        const unsigned p = acc() * regs()[0x70];
        acc() = static_cast<uint8_t>(p);
        regs()[0x70] = static_cast<uint8_t>(p >> 8);
        pswr() = static_cast<uint8_t>((pswr() & ~(psw::CY | psw::OV)) | (p > 0xFF ? psw::OV : 0));
        break;
    }
    case 0xA6: case 0xA7: { const uint8_t v = rd_direct<O>(h, b1); wr_iram<O>(RI, v); break; }
    case 0xA8: case 0xA9: case 0xAA: case 0xAB: case 0xAC: case 0xAD: case 0xAE: case 0xAF: WR_RN(rd_direct<O>(h, b1)); break;
    // --- 0xB0-0xBF
    case 0xB0: if (rd_bit<O>(h, b1, false)) set_cy(false); break;  // ANL C,/bit
    case 0xB2: wr_bit<O>(h, b1, !rd_bit<O>(h, b1, true)); break;  // CPL bit
    case 0xB3: pswr() ^= psw::CY; break;
    case 0xB4: set_cy(acc() < b1); branch(h, acc() != b1, rel2, op); break;
    case 0xB5: { const uint8_t v = rd_direct<O>(h, b1); set_cy(acc() < v); branch(h, acc() != v, rel2, op); break; }
    case 0xB6: case 0xB7: { const uint8_t v = rd_iram<O>(RI); set_cy(v < b1); branch(h, v != b1, rel2, op); break; }
    case 0xB8: case 0xB9: case 0xBA: case 0xBB: case 0xBC: case 0xBD: case 0xBE: case 0xBF: {
        const uint8_t v = RD_RN;
        set_cy(v < b1);
        branch(h, v != b1, rel2, op);
        break;
    }
    // --- 0xC0-0xCF
    case 0xC0: {  // PUSH: SP is incremented first, then the operand read (PUSH SP pushes SP + 1)
        if constexpr (O) if (regs()[0x01] == 0xFF) [[unlikely]] report_wrap();
        const uint8_t sp = ++regs()[0x01];
        const uint8_t v = rd_direct<O>(h, b1);
        wr_iram<O>(sp, v);
        break;
    }
    case 0xC2: wr_bit<O>(h, b1, false); break;
    case 0xC3: set_cy(false); break;
    case 0xC4: acc() = static_cast<uint8_t>(acc() << 4 | acc() >> 4); break;
    case 0xC5: { const uint8_t v = rd_direct<O>(h, b1); wr_direct<O>(h, b1, acc()); acc() = v; break; }
    case 0xC6: case 0xC7: { const uint8_t at = RI; const uint8_t v = rd_iram<O>(at); wr_iram<O>(at, acc()); acc() = v; break; }
    case 0xC8: case 0xC9: case 0xCA: case 0xCB: case 0xCC: case 0xCD: case 0xCE: case 0xCF: {
        const uint8_t v = RD_RN;
        WR_RN(acc());
        acc() = v;
        break;
    }
    // --- 0xD0-0xDF
    case 0xD0: { const uint8_t v = pop<O>(); wr_direct<O>(h, b1, v); break; }
    case 0xD2: wr_bit<O>(h, b1, true); break;
    case 0xD3: set_cy(true); break;
    case 0xD4: {  // DA A
        unsigned v = acc();
        bool c = cy();
        if ((v & 0x0F) > 9 || (pswr() & psw::AC)) {
            v += 0x06;
            if (v > 0xFF) c = true;
            v &= 0xFF;
        }
        if ((v >> 4) > 9 || c) {
            v += 0x60;
            if (v > 0xFF) c = true;
            v &= 0xFF;
        }
        acc() = static_cast<uint8_t>(v);
        set_cy(c);
        break;
    }
    case 0xD5: {  // DJNZ direct,rel
        const uint8_t v = static_cast<uint8_t>(rd_direct_rmw<O>(h, b1) - 1);
        wr_direct<O>(h, b1, v);
        branch(h, v != 0, rel2, op);
        break;
    }
    case 0xD6: case 0xD7: {  // XCHD A,@Ri
        const uint8_t at = RI;
        const uint8_t m = rd_iram<O>(at);
        const uint8_t a = acc();
        acc() = static_cast<uint8_t>((a & 0xF0) | (m & 0x0F));
        wr_iram<O>(at, static_cast<uint8_t>((m & 0xF0) | (a & 0x0F)));
        break;
    }
    case 0xD8: case 0xD9: case 0xDA: case 0xDB: case 0xDC: case 0xDD: case 0xDE: case 0xDF: {
        const uint8_t v = static_cast<uint8_t>(RD_RN - 1);
        WR_RN(v);
        branch(h, v != 0, rel1, op);
        break;
    }
    // --- 0xE0-0xEF
    case 0xE0: acc() = movx_read<O>(dptr()); break;
    case 0xE2: case 0xE3: acc() = movx_read<O>(ri_xaddr<O>(op & 1)); break;
    case 0xE4: acc() = 0; break;
    case 0xE5: acc() = rd_direct<O>(h, b1); break;
    case 0xE6: case 0xE7: acc() = rd_iram<O>(RI); break;
    case 0xE8: case 0xE9: case 0xEA: case 0xEB: case 0xEC: case 0xED: case 0xEE: case 0xEF: acc() = RD_RN; break;
    // --- 0xF0-0xFF
    case 0xF0: movx_write<O>(h, dptr(), acc()); break;
    case 0xF2: case 0xF3: movx_write<O>(h, ri_xaddr<O>(op & 1), acc()); break;
    case 0xF4: acc() = static_cast<uint8_t>(~acc()); break;
    case 0xF5: wr_direct<O>(h, b1, acc()); break;
    case 0xF6: case 0xF7: wr_iram<O>(RI, acc()); break;
    case 0xF8: case 0xF9: case 0xFA: case 0xFB: case 0xFC: case 0xFD: case 0xFE: case 0xFF: WR_RN(acc()); break;
    }
#undef RN_ADDR
#undef b1
#undef b2
#undef rel1
#undef rel2
#undef RD_RN
#undef WR_RN
#undef RI
}

template StopReason Cpu::loop<false>(const Limits&);
template StopReason Cpu::loop<true>(const Limits&);

}  // namespace iss
