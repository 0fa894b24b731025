// UART0 (DS §22, c8051f41x.md §5.2) and the generic 8052's serial port in modes 0-3.
//
// Datasheet decisions:
//  - Baud = Timer 1 overflow rate / 2: one bit is two overflows (DS §22.1, Table 22.1).
//    Only Timer 1 in mode 2 on an internal clock with TR1 = 1 and GATE1 = 0 is accepted as
//    the baud source (Timers::t1_baud_source); otherwise SBUF0 writes warn and send
//    nothing, and arriving frames are lost (warned).
//  - TX: the bit clock ticks every 2 Timer 1 overflows; the divide-by-2 phase is taken
//    from the first overflow Timers reports when the first frame is sent, and kept while
//    Timer 1 stays on the same overflow grid. A write to SBUF0 starts the frame at the
//    next bit-clock tick (at or after the write); a write while a frame is still being
//    sent queues the new frame to start when the previous stop bit ends, so back-to-back
//    frames are exactly 10 (11) bit times apart. A write before the previous frame's TI0
//    is warned (the real UART has no transmit buffer). TI0 rises at the start of the stop
//    bit (end of the last data bit).
//  - RX: the receiver's own timer is restarted by the start bit (DS §22.1: "reloaded from
//    TH1 when a start bit is detected"), so sample instants are relative to the start
//    edge. RI0 rises in the middle of the stop bit (the stop-bit sampling time). A byte is
//    loaded into SBUF0 only if RI0 = 0 and, with MCE0 = 1, the stop bit (8-bit mode) or
//    the 9th bit (9-bit mode) is 1; otherwise it is lost (an overrun when RI0 = 1). RB80
//    gets the stop bit (8-bit mode) or the 9th bit. REN0 must be 1 from the start bit to
//    the stop bit for the frame to be seen.
//  - The bit time of a frame is fixed when it starts: Timer 1 changes during a frame do
//    not stretch it.
//  - SCON0 bit 6 is unused and reads 1 (reset value 0x40).
//  - Generic 8052 (Intel MCS-51 User's Manual, "Serial Interface"): modes 1 (8-bit) and
//    3 (9-bit): one bit = 32 Timer 1 overflows (16 with PCON.SMOD), or 16 Timer 2
//    overflows when T2CON.TCLK (transmit) / RCLK (receive) is set. SM2 filters like MCE0.
//  - 8052 mode 2 (9-bit, fixed baud): one bit = 64 oscillator clocks (32 with SMOD), on a
//    free-running divider that starts at reset (cycle 0); frames start on its bit grid
//    like modes 1/3; TI at the start of the stop bit, RI in the middle of the stop bit,
//    RB8 = the 9th bit, SM2 filters on it. TCLK/RCLK do not apply.
//  - 8052 mode 0 (shift register, SYSCLK/12): one bit per machine cycle (12 clocks).
//    "Write to SBUF" is at S6P2 of the write's machine cycle c (the last machine cycle of
//    the writing instruction); bit k is shifted out on RXD at S6P2 of machine cycle
//    c + 1 + k, and TI is set at S1P1 of machine cycle c + 10 ("the 10th machine cycle
//    after write to SBUF"), i.e. 108 clocks after the end of the writing instruction when
//    instructions are on the machine-cycle grid. TXD carries the shift clock (low S3P1 to
//    S6P1 of each bit's cycle). Reception starts when a write to SCON leaves REN = 1 and
//    RI = 0; RI is set at S1P1 of machine cycle c + 10 after that write, and SBUF gets the
//    next byte of the --uart-in stream, or 0xFF (RXD idle high) when there is none.
#include "f41x/uart0.h"
#include "core/device.h"

#include <algorithm>

#include <fmt/format.h>

#include "f41x/machine.h"
#include "f41x/timers.h"

namespace iss {
namespace {

using sfr_c8051f41x::SCON0;

using sfr_c8051f41x::SBUF0;
using sfr_c8051f41x::PCON;
using sfr_i8052::T2CON;  // generic 8052: SMOD, RCLK/TCLK
// SCON0 (the 8052's SCON: SM0, SM1, SM2, REN, TB8, RB8, TI, RI)
constexpr uint8_t S0MODE = 0x80, SCON0_UNUSED = 0x40, MCE0 = 0x20, REN0 = 0x10, TB80 = 0x08,
                  RB80 = 0x04, TI0 = 0x02, RI0 = 0x01;
constexpr uint8_t SM_MASK = 0xC0, SM_MODE0 = 0x00, SM_MODE1 = 0x40, SM_MODE2 = 0x80, SM_MODE3 = 0xC0;
constexpr uint8_t SMOD = 0x80;
constexpr uint8_t RCLK = 0x20, TCLK = 0x10;

constexpr uint64_t kF411OverflowsPerBit = 2;
constexpr uint64_t k8052OverflowsPerBit = 32, k8052SmodOverflowsPerBit = 16, k8052T2OverflowsPerBit = 16;
constexpr unsigned k8BitFrame = 10, k9BitFrame = 11;  // start + 8 (9) data + stop
constexpr uint64_t kMachineCycle = 12;                  // 8052 oscillator clocks per machine cycle
constexpr uint64_t kMode0Bits = 8, kMode0FlagCycle = 10;  // TI/RI at S1P1 of cycle c + 10
constexpr uint64_t kMode2Bit = 64, kMode2SmodBit = 32;
constexpr uint8_t kMode0IdleRx = 0xFF;
constexpr uint16_t kNinthBit = 0x100;
constexpr size_t kMaxTxRecords = 100000;  // in the report

// The first grid point at or after x, on the grid anchor + k * step (k of either sign).
Cycles next_boundary(Cycles anchor, Cycles step, Cycles x) {
    if (x >= anchor) return Cycles{anchor.n + (x.n - anchor.n + step.n - 1) / step.n * step.n};
    return Cycles{anchor.n - (anchor.n - x.n) / step.n * step.n};
}

}  // namespace

Uart0::Uart0(Machine& m) : Peripheral(m, "uart0"), f411_(m.device().family == DeviceFamily::C8051F41x) {
    claim({SCON0, SBUF0});
}

void Uart0::connect() {
    timers_ = m_.find<Timers>();
    if (timers_) timers_->add_config_listener([this](Cycles) { resume_feed(); });
}

void Uart0::on_reset(ResetCause) {
    // A frame being sent is cut off; the receive queue stays (the host keeps sending),
    // and REN0 = 0 now makes the receiver ignore it.
    tx_.clear();
    tx_busy_until_ = Cycles{0};
    tx_grid_.reset();
    ren_since_ = kNever;
    m0_rx_ri_ = kNever;
    reschedule();
}

// ---------------------------------------------------------------------------------------
// Configuration

unsigned Uart0::frame_bits() const {
    const uint8_t scon = bus_.reg(SCON0);
    if (f411_) return (scon & S0MODE) ? k9BitFrame : k8BitFrame;
    switch (scon & SM_MASK) {
    case SM_MODE1: return k8BitFrame;
    case SM_MODE2:
    case SM_MODE3: return k9BitFrame;
    default: return 0;
    }
}

std::optional<Uart0::BitClock> Uart0::bit_clock(bool rx) const {
    if (!timers_) return std::nullopt;
    std::optional<Timers::Periodic> p;
    uint64_t per_bit = kF411OverflowsPerBit;
    if (!f411_ && (bus_.reg(SCON0) & SM_MASK) == SM_MODE2) {
        const Cycles bit{(bus_.reg(PCON) & SMOD) ? kMode2SmodBit : kMode2Bit};
        return BitClock{bit, bit, Cycles{0}};
    }
    if (f411_) {
        p = timers_->t1_baud_source();
    } else if (bus_.reg(T2CON) & (rx ? RCLK : TCLK)) {
        p = timers_->t2_baud_source();
        per_bit = k8052T2OverflowsPerBit;
    } else {
        p = timers_->t1_baud_source();
        per_bit = (bus_.reg(PCON) & SMOD) ? k8052SmodOverflowsPerBit : k8052OverflowsPerBit;
    }
    if (!p) return std::nullopt;
    return BitClock{Cycles{p->period.n * per_bit}, p->period, p->reference};
}

bool Uart0::can_receive() const { return (bus_.reg(SCON0) & REN0) && bit_time().has_value(); }

std::optional<Cycles> Uart0::bit_time() const {
    auto bc = bit_clock(false);
    if (!bc) return std::nullopt;
    return bc->bit;
}

// ---------------------------------------------------------------------------------------
// Transmit

bool Uart0::mode0() const { return !f411_ && (bus_.reg(SCON0) & SM_MASK) == SM_MODE0; }

Cycles Uart0::mode0_cycle_start(uint64_t after_write) const {
    // The write's machine cycle c is the one holding the last clock before now().
    const uint64_t t = now().n;
    const uint64_t c = t ? (t - 1) / kMachineCycle : 0;
    return Cycles{(c + after_write) * kMachineCycle};
}

void Uart0::transmit(uint8_t value) {
    if (mode0()) {
        if (!tx_.empty() && now() < tx_.back().ti)
            m_.warn("uart", "SBUF written in mode 0 before TI of the previous byte: the byte is queued after it");
        TxFrame f;
        f.frame = value;
        f.nine = false;
        f.mode0 = true;
        const Cycles first = mode0_cycle_start(1);
        const Cycles shift0 = std::max(first, tx_busy_until_);
        f.start = Cycles{shift0.n + kMachineCycle - 1};  // S6P2 of the first bit's cycle
        f.ti = Cycles{shift0.n + (kMode0FlagCycle - 1) * kMachineCycle};
        f.end = f.ti;
        tx_busy_until_ = f.ti;
        tx_.push_back(f);
        return;
    }
    const unsigned nbits = frame_bits();
    const auto bc = bit_clock(false);
    if (!bc) {
        m_.warn("uart", "SBUF0 written while Timer 1 is not a baud generator (mode 2, internal clock, TR1 = 1, "
                        "GATE1 = 0): nothing is transmitted");
        return;
    }
    // Keep the bit clock's phase while Timer 1 stays on the same overflow grid.
    const bool same_grid = tx_grid_ && tx_grid_->bit == bc->bit && tx_grid_->period == bc->period &&
                           (static_cast<int64_t>(bc->reference.n - tx_grid_->reference.n) %
                            static_cast<int64_t>(bc->period.n)) == 0;
    if (!same_grid) tx_grid_ = *bc;
    if (!tx_.empty() && now() < tx_.back().ti)
        m_.warn("uart", "SBUF0 written before TI0 of the previous frame (no transmit buffer on the real UART): "
                        "the frame is queued after it");
    const Cycles start = next_boundary(tx_grid_->reference, bc->bit, std::max(now(), tx_busy_until_));
    const bool nine = nbits == k9BitFrame;
    TxFrame f;
    f.frame = static_cast<uint16_t>(value | ((nine && (bus_.reg(SCON0) & TB80)) ? kNinthBit : 0));
    f.nine = nine;
    f.start = start;
    f.ti = Cycles{start.n + (nbits - 1) * bc->bit.n};
    f.end = Cycles{start.n + nbits * bc->bit.n};
    tx_busy_until_ = f.end;
    tx_.push_back(f);
}

void Uart0::finish_tx(const TxFrame& f) {
    reg(SCON0) |= TI0;
    cpu_.irq().reevaluate(f.ti);
    if (tx_log_.size() < kMaxTxRecords) {
        // The whole log at once (address space only: its pages are faulted in as it
        // fills): growing by doubling faulted in and copied twice as many pages, 1.7 % of
        // a run that sends continuously (perf).
        if (tx_log_.capacity() == 0) tx_log_.reserve(kMaxTxRecords);
        tx_log_.push_back({f.frame, f.start, f.end});
    }
    if (f.mode0) {
        wave_mode0(f.frame, Cycles{f.start.n - (kMachineCycle - 1)});
    } else if (wave_tx_ >= 0) {
        const unsigned nbits = f.nine ? k9BitFrame : k8BitFrame;
        wave_frame(wave_tx_, f.frame, f.nine, f.start, Cycles{(f.end.n - f.start.n) / nbits});
    }
    if (capture_) {
        std::fputc(f.frame & 0xFF, capture_);
        std::fflush(capture_);
    }
    m_.board().uart_tx(f.frame, f.start, f.end);
}

// ---------------------------------------------------------------------------------------
// Receive

void Uart0::receive(uint16_t frame, Cycles start) {
    RxFrame f;
    f.frame = frame;
    f.start = start;
    auto pos = std::upper_bound(rx_.begin(), rx_.end(), start,
                                [](Cycles s, const RxFrame& r) { return s < r.start; });
    rx_.insert(pos, f);
    process(now());
    reschedule();
}

void Uart0::feed_rx(std::vector<uint8_t> bytes, Cycles first_start, unsigned gap_bits) {
    feed_gap_ = gap_bits;
    feed_.insert(feed_.end(), bytes.begin(), bytes.end());
    // A fed frame not yet started carries the stream on; otherwise start a new one.
    const bool chained = std::any_of(rx_.begin(), rx_.end(), [](const RxFrame& r) { return r.feed && !r.resolved; });
    if (chained || feed_.empty()) return;
    RxFrame f;
    f.frame = feed_.front();
    feed_.pop_front();
    f.start = std::max(first_start, now());
    f.feed = true;
    auto pos = std::upper_bound(rx_.begin(), rx_.end(), f.start,
                                [](Cycles s, const RxFrame& r) { return s < r.start; });
    rx_.insert(pos, f);
    process(now());
    reschedule();
}

bool Uart0::resolve(RxFrame& f, Cycles) {
    const unsigned nbits = frame_bits();
    const auto bc = bit_clock(true);
    bool ready = nbits && bc;
    if (f.feed && !(bus_.reg(SCON0) & REN0)) ready = false;
    if (!ready) {
        if (f.feed) {
            f.waiting = true;  // the stream resumes when the receiver is configured
            return true;
        }
        m_.warn("uart", "a frame arrived on RX0 while UART0 has no baud source (Timer 1 in mode 2 on an internal "
                        "clock with TR1 = 1) or is in shift-register mode 0 (the 8052 drives the clock): it is lost");
        ++rx_dropped_;
        return false;
    }
    const uint64_t bit = bc->bit.n;
    f.resolved = true;
    f.nine = nbits == k9BitFrame;
    f.ri = Cycles{f.start.n + (nbits - 1) * bit + bit / 2};
    if (wave_rx_ >= 0) wave_frame(wave_rx_, f.frame, f.nine, f.start, bc->bit);
    if (f.feed && !feed_.empty()) {
        next_feed_ = RxFrame{};
        next_feed_->frame = feed_.front();
        next_feed_->start = Cycles{f.start.n + (nbits + feed_gap_) * bit};
        next_feed_->feed = true;
        feed_.pop_front();
    }
    return true;
}

void Uart0::finish_rx(const RxFrame& f) {
    uint8_t& scon = reg(SCON0);
    if (!(scon & REN0) || ren_since_ > f.start) {
        ++rx_ignored_;
        return;
    }
    const bool bit9 = f.nine ? (f.frame & kNinthBit) != 0 : !(f.frame & kRxStopBitLow);
    if ((scon & MCE0) && !bit9) {
        ++rx_filtered_;
        return;
    }
    if (scon & RI0) {
        ++rx_overruns_;  // single-buffered: the byte in SBUF0 is kept, this one is lost
        return;
    }
    reg(SBUF0) = static_cast<uint8_t>(f.frame);
    scon = static_cast<uint8_t>((bit9 ? scon | RB80 : scon & ~RB80) | RI0);
    ++rx_loaded_;
    cpu_.irq().reevaluate(f.ri);
}

std::optional<uint8_t> Uart0::take_fed_byte() {
    for (auto it = rx_.begin(); it != rx_.end(); ++it) {
        if (!it->feed || it->resolved) continue;
        const auto byte = static_cast<uint8_t>(it->frame);
        if (!feed_.empty()) {
            it->frame = feed_.front();
            feed_.pop_front();
        } else {
            rx_.erase(it);
        }
        return byte;
    }
    return std::nullopt;
}

void Uart0::finish_mode0_rx() {
    const Cycles ri = m0_rx_ri_;
    m0_rx_ri_ = kNever;
    uint8_t& scon = reg(SCON0);
    if (!mode0() || !(scon & REN0)) return;
    const uint8_t byte = take_fed_byte().value_or(kMode0IdleRx);
    reg(SBUF0) = byte;
    scon |= RI0;
    ++rx_loaded_;
    if (wave_rx_ >= 0) {
        // The 8 bits were sampled at S5P2 of cycles c + 2 .. c + 9; draw them from c + 1.
        const uint64_t c1 = ri.n - (kMode0FlagCycle - 1) * kMachineCycle;
        bool level = true;
        for (uint64_t k = 0; k < kMode0Bits; ++k) {
            const bool v = (byte >> k) & 1;
            if (v != level) wave_->change(wave_rx_, v, Cycles{c1 + k * kMachineCycle});
            level = v;
        }
        if (!level) wave_->change(wave_rx_, 1, Cycles{c1 + kMode0Bits * kMachineCycle});
    }
    cpu_.irq().reevaluate(ri);
}

void Uart0::wave_mode0(uint16_t frame, Cycles first_cycle) {
    // Mode 0: data on RXD (the "rx" signal) from S6P2 of each bit's cycle, the shift
    // clock on TXD ("tx"): low from S3P1 to S6P1 of each bit's cycle.
    if (wave_rx_ >= 0) {
        bool level = true;
        for (uint64_t k = 0; k < kMode0Bits; ++k) {
            const bool v = (frame >> k) & 1;
            if (v != level) wave_->change(wave_rx_, v, Cycles{first_cycle.n + k * kMachineCycle + kMachineCycle - 1});
            level = v;
        }
        if (!level) wave_->change(wave_rx_, 1, Cycles{first_cycle.n + kMode0Bits * kMachineCycle + kMachineCycle - 1});
    }
    if (wave_tx_ >= 0) {
        for (uint64_t k = 0; k < kMode0Bits; ++k) {
            const uint64_t c = first_cycle.n + (k + 1) * kMachineCycle;  // S3P1..S6P1 of the cycle after the data change
            wave_->change(wave_tx_, 0, Cycles{c + 4});
            wave_->change(wave_tx_, 1, Cycles{c + 10});
        }
    }
}

void Uart0::resume_feed() {
    bool any = false;
    for (auto& f : rx_) {
        if (!f.waiting) continue;
        f.waiting = false;
        f.start = std::max(f.start, now());
        any = true;
    }
    if (!any) return;
    process(now());
    reschedule();
}

// ---------------------------------------------------------------------------------------
// Events

void Uart0::process(Cycles now) {
    if (in_process_) return;  // a board callback fed us a frame: the outer loop sees it
    in_process_ = true;
    for (;;) {
        const Cycles t_tx = tx_.empty() ? kNever : tx_.front().ti;
        Cycles t_rx = kNever;
        if (!rx_.empty()) {
            const RxFrame& h = rx_.front();
            t_rx = h.resolved ? h.ri : (h.waiting ? kNever : h.start);
        }
        const Cycles t_m0 = m0_rx_ri_;
        if (t_tx > now && t_rx > now && t_m0 > now) break;
        if (t_m0 <= now && t_m0 <= t_tx && t_m0 <= t_rx) {
            finish_mode0_rx();
        } else if (t_tx <= t_rx) {
            const TxFrame f = tx_.front();
            tx_.pop_front();
            finish_tx(f);
        } else if (!rx_.front().resolved) {
            if (!resolve(rx_.front(), now)) rx_.pop_front();
            if (next_feed_) {
                const RxFrame n = *next_feed_;
                next_feed_.reset();
                auto pos = std::upper_bound(rx_.begin(), rx_.end(), n.start,
                                            [](Cycles s, const RxFrame& r) { return s < r.start; });
                rx_.insert(pos, n);
            }
        } else {
            const RxFrame f = rx_.front();
            rx_.pop_front();
            finish_rx(f);
        }
    }
    in_process_ = false;
}

void Uart0::reschedule() {
    Cycles next = std::min(m0_rx_ri_, tx_.empty() ? kNever : tx_.front().ti);
    if (!rx_.empty()) {
        const RxFrame& h = rx_.front();
        const Cycles t = h.resolved ? h.ri : (h.waiting ? kNever : h.start);
        next = std::min(next, t);
    }
    if (next == kNever) cancel();
    else schedule(next);
}

void Uart0::on_event(Cycles now) {
    process(now);
    reschedule();
}

// ---------------------------------------------------------------------------------------
// SFRs

uint8_t Uart0::sfr_read(uint8_t addr, bool) {
    process(now());  // a TI/RI instant inside this instruction is visible to it
    reschedule();
    if (addr == SCON0 && f411_) return bus_.reg(addr) | SCON0_UNUSED;
    return bus_.reg(addr);
}

void Uart0::sfr_write(uint8_t addr, uint8_t value) {
    process(now());
    if (addr == SBUF0) {
        transmit(value);  // SBUF0 reads return the receive buffer: the write is not stored
    } else if (addr == SCON0) {
        const uint8_t old = reg(addr);
        reg(addr) = f411_ ? static_cast<uint8_t>(value | SCON0_UNUSED) : value;
        if ((value & REN0) && !(old & REN0)) ren_since_ = now();
        if (!(value & REN0)) ren_since_ = kNever;
        if (mode0()) {
            // REN = 1 and RI = 0 after a write to SCON starts a mode-0 reception.
            m0_rx_ri_ = ((value & (REN0 | RI0)) == REN0) ? mode0_cycle_start(kMode0FlagCycle) : kNever;
        } else {
            m0_rx_ri_ = kNever;
        }
        if ((value & REN0) && !mode0()) resume_feed();
    } else {
        reg(addr) = value;
    }
    reschedule();
}

// ---------------------------------------------------------------------------------------
// Waveform and report

void Uart0::attach_waveform(Waveform* w) {
    wave_ = w;
    wave_tx_ = wave_rx_ = -1;
    if (!w) return;
    wave_tx_ = w->add_signal("uart0", "tx", 1);
    wave_rx_ = w->add_signal("uart0", "rx", 1);
    // Both lines idle high.
    if (wave_tx_ >= 0) w->change(wave_tx_, 1, now());
    if (wave_rx_ >= 0) w->change(wave_rx_, 1, now());
}

void Uart0::wave_frame(int id, uint16_t frame, bool nine, Cycles start, Cycles bit) {
    const unsigned data_bits = nine ? 9 : 8;
    bool level = true;
    auto put = [&](unsigned index, bool v) {
        if (v == level) return;
        level = v;
        wave_->change(id, v, Cycles{start.n + index * bit.n});
    };
    put(0, false);  // start bit
    for (unsigned i = 0; i < data_bits; ++i) put(1 + i, (frame >> i) & 1);
    const bool stop = !(frame & kRxStopBitLow);
    put(1 + data_bits, stop);
    put(2 + data_bits, true);  // idle after a (bad) stop bit
}

nlohmann::json Uart0::report() const {
    nlohmann::json tx = nlohmann::json::array();
    for (const auto& r : tx_log_) {
        nlohmann::json e = {{"byte", r.frame & 0xFF},
                            {"start_cycle", r.start.n},
                            {"end_cycle", r.end.n},
                            {"seconds", m_.clock().seconds(r.start)}};
        if (r.frame & kNinthBit) e["bit8"] = 1;
        tx.push_back(std::move(e));
    }
    return {{"tx", tx},
            {"tx_frames", tx_log_.size()},
            {"rx_loaded", rx_loaded_},
            {"rx_overruns", rx_overruns_},
            {"rx_mce_filtered", rx_filtered_},
            {"rx_ignored", rx_ignored_},
            {"rx_lost_no_baud", rx_dropped_}};
}


}  // namespace iss
