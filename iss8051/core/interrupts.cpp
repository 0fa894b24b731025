#include "core/interrupts.h"

#include <bit>
#include <stdexcept>

namespace iss {

InterruptController::InterruptController(const DeviceConfig& dev, SfrBus& bus, Scheduler& sched,
                                         const Cycles& now)
    : dev_(dev), bus_(bus), sched_(sched), now_(now) {
    id_ = sched_.add(this);
    const size_t n = dev_.irqs.size();
    if (n > 32) throw std::logic_error("InterruptController: more than 32 interrupt sources");
    raised_at_.assign(n, Cycles{0});
    counts_.assign(n, 0);
    for (const auto& s : dev_.irqs) {
        bits_.push_back({static_cast<uint8_t>(s.flag_sfr & 0x7F), static_cast<uint8_t>(s.flag_sfr ? s.flag_mask : 0),
                         static_cast<uint8_t>(s.enable_sfr & 0x7F), static_cast<uint8_t>(1u << s.enable_bit),
                         static_cast<uint8_t>(s.priority_sfr & 0x7F), static_cast<uint8_t>(1u << s.priority_bit)});
        bus_.claim(s.enable_sfr, this);
        bus_.claim(s.priority_sfr, this);
        if (s.flag_sfr) bus_.watch(s.flag_sfr);
    }
    bus_.claim(sfr::IE, this);
    bus_.claim(sfr::IP, this);
    // The flag registers, in the order of their first source, and their value tables
    // (filled for the values within the register's flag bits: the look-up masks first).
    flag_table_.reserve(256 * bits_.size());
    for (unsigned s = 0; s < bits_.size(); ++s) {
        if (!bits_[s].flag_mask) continue;
        const uint8_t reg = bits_[s].flag;
        bool seen = false;
        for (const FlagReg& f : flag_regs_) seen |= f.reg == reg;
        if (seen) continue;
        FlagReg f{reg, 0};
        for (unsigned t = s; t < bits_.size(); ++t)
            if (bits_[t].flag_mask && bits_[t].flag == reg) f.mask |= bits_[t].flag_mask;
        flag_regs_.push_back(f);
        const size_t base = flag_table_.size();
        flag_table_.resize(base + 256, 0);
        for (unsigned v = f.mask;; v = (v - 1) & f.mask) {  // every subset of the mask
            for (unsigned t = s; t < bits_.size(); ++t)
                if (bits_[t].flag == reg && (v & bits_[t].flag_mask)) flag_table_[base + v] |= 1u << t;
            if (v == 0) break;
        }
    }
    decode_enables();
}

void InterruptController::reset() {
    depth_ = 0;
    hold_ = false;
    look_ = false;
    lines_ = 0;
    was_requested_ = 0;
    decode_enables();
    best_ = -1;
    best_at_ = kNever;
    sched_.cancel(id_);
}

uint8_t InterruptController::sfr_read(uint8_t addr, bool) {
    // IP bit 7 is unused on the F41x and reads 1.
    if (addr == sfr::IP) return bus_.reg(addr) | dev_.ip_reads_one;
    return bus_.reg(addr);
}

void InterruptController::sfr_write(uint8_t addr, uint8_t value) {
    bus_.reg(addr) = value;
    decode_enables();
    reevaluate();
    bool is_enable = addr == sfr::IE;
    for (const auto& s : dev_.irqs) is_enable |= addr == s.enable_sfr;
    if (is_enable)
        for (auto& fn : enable_listeners_) fn();
}

bool InterruptController::source_enabled(unsigned source) const {
    return (bus_.reg(sfr::IE) & 0x80) && enabled(source);
}

int InterruptController::find_source(std::string_view name) const {
    for (unsigned i = 0; i < dev_.irqs.size(); ++i)
        if (name == dev_.irqs[i].name) return static_cast<int>(i);
    return -1;
}

void InterruptController::decode_enables() {
    const uint8_t* r = bus_.storage();
    enabled_ = high_ = 0;
    for (unsigned s = 0; s < bits_.size(); ++s) {
        const Bits& b = bits_[s];
        if (r[b.enable] & b.enable_mask) enabled_ |= 1u << s;
        if (r[b.priority] & b.priority_mask) high_ |= 1u << s;
    }
}

void InterruptController::reevaluate(Cycles raised_at) {
    raised_override_ = raised_at < now_ ? raised_at : now_;
    reevaluate();
    raised_override_ = kNever;
}

void InterruptController::set_line(unsigned source, bool level) {
    const uint32_t bit = 1u << source;
    if (((lines_ & bit) != 0) == level) return;
    lines_ ^= bit;
    reevaluate();
}

void InterruptController::set_line(unsigned source, bool level, Cycles at) {
    const uint32_t bit = 1u << source;
    if (((lines_ & bit) != 0) == level) return;
    lines_ ^= bit;
    reevaluate(at);
}

bool InterruptController::requested(unsigned s) const {
    const auto& d = dev_.irqs[s];
    return (lines_ >> s & 1) || (d.flag_sfr && (bus_.reg(d.flag_sfr) & d.flag_mask));
}

bool InterruptController::enabled(unsigned s) const {
    const auto& d = dev_.irqs[s];
    return (bus_.reg(d.enable_sfr) >> d.enable_bit) & 1;
}

int InterruptController::priority(unsigned s) const {
    const auto& d = dev_.irqs[s];
    return (bus_.reg(d.priority_sfr) >> d.priority_bit) & 1;
}

void InterruptController::reevaluate() {
    // Called after every write to a flag register: one pass over the flag registers
    // (requested(), enabled() and priority() per source, without the lookups).
    const Cycles now = raised_override_ == kNever ? now_ : raised_override_;
    const uint8_t* r = bus_.storage();
    uint32_t req = lines_;
    const uint32_t* table = flag_table_.data();
    for (const FlagReg& f : flag_regs_) {
        req |= table[r[f.reg] & f.mask];
        table += 256;
    }
    const uint32_t en = enabled_, high = high_;
    const uint32_t changed = req ^ was_requested_;
    was_requested_ = req;
    for (uint32_t c = changed; c; c &= c - 1) {
        const unsigned s = static_cast<unsigned>(std::countr_zero(c));
        const bool on = req >> s & 1;
        if (on) raised_at_[s] = now;
        if (request_observer_) request_observer_(s, on, now);
    }
    best_ = -1;
    int best_prio = -1;
    const uint32_t ready = (bus_.reg(sfr::IE) & 0x80) ? req & en : 0;
    // The highest priority first; ties are broken by the fixed order of the table (lowest
    // number first).
    if (ready & high) {
        best_ = std::countr_zero(ready & high);
        best_prio = 1;
    } else if (ready) {
        best_ = std::countr_zero(ready);
        best_prio = 0;
    }
    if (best_ >= 0 && best_prio <= in_service_level()) best_ = -1;
    if (best_ < 0) {
        best_at_ = kNever;
        sched_.cancel(id_);
        return;
    }
    best_at_ = raised_at_[best_] + Cycles{kRecognitionClocks};
    sched_.schedule(id_, best_at_);
}

void InterruptController::on_event(Cycles) {
    // Keep the core checking at every boundary while a request is serviceable; the
    // vector (or a RETI hold) then changes the state. The core pokes the scheduler after
    // run_due() when it did not vector (take_look): a poke from here would cost a look at
    // the boundary after every vector.
    look_ |= best_ >= 0;
}

int InterruptController::ready(Cycles boundary) const {
    if (best_ < 0 || boundary < best_at_) return -1;
    return best_;
}

uint16_t InterruptController::acknowledge(unsigned source) {
    const auto& d = dev_.irqs[source];
    if (d.flag_sfr && d.hw_clear_mask) {
        const bool edge_only = d.edge_bit >= 0;
        if (!edge_only || ((bus_.reg(sfr::TCON) >> d.edge_bit) & 1)) bus_.reg(d.flag_sfr) &= ~d.hw_clear_mask;
    }
    levels_[depth_ < 2 ? depth_ : 1] = priority(source);
    if (depth_ < 2) ++depth_;
    ++counts_[source];
    reevaluate();
    return d.vector;
}

void InterruptController::on_reti() {
    if (depth_ > 0) --depth_;
    hold_ = true;
    reevaluate();
}

}  // namespace iss
