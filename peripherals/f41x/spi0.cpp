// SPI0 (DS §23 p.217-229, f41x_blocks.md §1).
//
// Datasheet rules, and the choices where it is silent:
//  - SPI0CKR (Def 23.3): f_SCK = SYSCLK / (2 (SPI0CKR + 1)); one bit cell = 2 (SPI0CKR + 1)
//    clocks, one byte = 16 (SPI0CKR + 1) clocks (Fig. 23.5). SPI0CKR is read when a byte
//    starts: a change during a byte does not stretch it.
//  - Master (§23.2): a write to SPI0DAT goes into the TX buffer (TXBMT = 0). If the shift
//    register is idle the byte moves into it on the clock after the write (f41x_blocks.md
//    §1.4: the start latency is not given; we take 1 clock), TXBMT returns to 1 then and
//    SPIBSY is 1 for the 16 (SPI0CKR + 1) clocks of the byte. A write while TXBMT = 0
//    sets WCOL and is ignored (Def 23.2). At the end of the byte SPIF = 1 and the byte
//    shifted in from MISO goes to the RX buffer (overwritten in master mode: no RXOVRN);
//    a byte waiting in the TX buffer starts on the same clock (back to back).
//  - Edges (Fig. 23.5): CKPOL = SCK idle level. CKPHA = 0: MSB on MOSI from the start of
//    the cell, SCK edges at start + k (SPI0CKR + 1), k = 1..16 (odd k: sample, even k:
//    next bit out); CKPHA = 1: edges at k = 0..15 (even k: bit out, odd k: sample).
//  - NSSMD (Def 23.2): 00 3-wire (NSS takes no pin), 01 4-wire slave / multi-master (NSS
//    an input), 1x 4-wire single master (NSS drives NSSMD0). MODF: NSS low while MSTEN = 1
//    and NSSMD = 01, checked on writes of SPI0CN/SPI0CFG; hardware clears MSTEN and SPIEN.
//  - SPI0CFG (Def 23.1): SPIBSY, SLVSEL (= NSS low), NSSIN (NSS pin), SRMT and RXBMT
//    read 1 in master mode. Only MSTEN, CKPHA, CKPOL are writable.
//  - Interrupt (§23.4): SPIF | WCOL | MODF | RXOVRN (the device table's flag mask 0xF0),
//    none cleared by hardware.
//  - Slave mode (MSTEN = 0) needs an external master, which no model provides: a byte
//    written in slave mode waits in the TX buffer (counted as slave_ignored in the report).
//  - Pins: SCK and MOSI are driven through the crossbar (XBR0.SPI0E; SCK, MISO, MOSI,
//    NSS in that order); MISO is the peer's output (drawn in the VCD as spi0.miso).
#include "f41x/spi0.h"
#include "core/device.h"

#include <algorithm>

#include <fmt/format.h>

#include "f41x/machine.h"
#include "f41x/ports.h"

namespace iss {
namespace {

using sfr_c8051f41x::SPI0CFG;

using sfr_c8051f41x::SPI0CKR;

using sfr_c8051f41x::SPI0DAT;

using sfr_c8051f41x::SPI0CN;
// SPI0CFG
constexpr uint8_t SPIBSY = 0x80, MSTEN = 0x40, CKPHA = 0x20, CKPOL = 0x10, SLVSEL = 0x08, NSSIN = 0x04,
                  SRMT = 0x02, RXBMT = 0x01;
constexpr uint8_t CFG_WRITABLE = MSTEN | CKPHA | CKPOL;
// SPI0CN
[[maybe_unused]] constexpr uint8_t SPIF = 0x80, WCOL = 0x40, MODF = 0x20, RXOVRN = 0x10, NSSMD1 = 0x08, NSSMD0 = 0x04,
                  TXBMT = 0x02, SPIEN = 0x01;
constexpr uint8_t NSSMD = NSSMD1 | NSSMD0;
constexpr int kSck = 0, kMosi = 1, kMiso = 2, kEnd = 3;
constexpr size_t kMaxLog = 100000;

}  // namespace

Spi0::Spi0(Machine& m) : Peripheral(m, "spi0") { claim({SPI0CFG, SPI0CKR, SPI0DAT, SPI0CN}); }

void Spi0::connect() {
    ports_ = m_.find<Ports>();
    if (ports_) {
        ports_->add_pin_listener([this](PinRef pin, bool level, Cycles at) {
            if (cs_pin_ && pin == *cs_pin_) set_selected(!level, at);
        });
    }
}

void Spi0::attach_peer(SpiPeer* peer, std::optional<PinRef> cs) {
    peer_ = peer;
    cs_pin_ = cs;
    selected_ = false;
    if (cs && ports_) set_selected(!ports_->pin_level(cs->port, cs->pin, now()), now());
}

void Spi0::on_reset(ResetCause) {
    tx_buf_.reset();
    start_at_ = kNever;
    busy_ = false;
    edges_.clear();
    rx_ = 0;
    if (!cs_pin_) set_selected(false, now());
    reschedule();
}

bool Spi0::master() const { return (bus_.reg(SPI0CFG) & MSTEN) && (bus_.reg(SPI0CN) & SPIEN); }

void Spi0::set_selected(bool sel, Cycles at) {
    if (sel == selected_) return;
    selected_ = sel;
    if (peer_) peer_->select(sel, at);
}

void Spi0::drive(int what, bool level, Cycles at) {
    if (levels_[what] == static_cast<int>(level)) return;
    levels_[what] = level;
    if (what == kSck) {
        if (ports_) ports_->drive_signal(XbarSignal::Sck, level, at);
        if (wave_sck_ >= 0) wave_->change(wave_sck_, level, at);
    } else if (what == kMosi) {
        if (ports_) ports_->drive_signal(XbarSignal::Mosi, level, at);
        if (wave_mosi_ >= 0) wave_->change(wave_mosi_, level, at);
    } else if (what == kMiso) {
        if (wave_miso_ >= 0) wave_->change(wave_miso_, level, at);
    }
}

void Spi0::update_nss(Cycles at) {
    const uint8_t cn = bus_.reg(SPI0CN);
    if (!(cn & NSSMD1)) return;
    const bool level = cn & NSSMD0;
    if (ports_) ports_->drive_signal(XbarSignal::Nss, level, at);
    if (wave_nss_ >= 0) wave_->change(wave_nss_, level, at);
    if (!cs_pin_) set_selected(!level, at);
}

void Spi0::check_modf(Cycles at) {
    uint8_t& cn = reg(SPI0CN);
    if (!(bus_.reg(SPI0CFG) & MSTEN) || !(cn & SPIEN) || (cn & NSSMD) != NSSMD0) return;
    if (ports_ && !ports_->signal_level(XbarSignal::Nss, at)) {
        cn = static_cast<uint8_t>((cn | MODF) & ~SPIEN);
        reg(SPI0CFG) &= static_cast<uint8_t>(~MSTEN);
        ++modf_;
        cpu_.irq().reevaluate(at);
    }
}

// ---------------------------------------------------------------------------------------
// Bytes

void Spi0::start_byte(Cycles t0) {
    busy_ = true;
    byte_start_ = t0;
    shift_mosi_ = *tx_buf_;
    tx_buf_.reset();
    reg(SPI0CN) |= TXBMT;
    start_at_ = kNever;
    shift_miso_ = (peer_ && selected_) ? peer_->exchange(shift_mosi_, t0) : 0xFF;
    const uint8_t cfg = bus_.reg(SPI0CFG);
    const bool cpha = cfg & CKPHA;
    bool sck = cfg & CKPOL;
    const uint64_t half = bus_.reg(SPI0CKR) + 1u;
    auto bit = [](uint8_t v, int i) { return ((v >> i) & 1) != 0; };
    if (!cpha) {
        edges_.push_back({t0, kMosi, bit(shift_mosi_, 7)});
        edges_.push_back({t0, kMiso, bit(shift_miso_, 7)});
    }
    for (int k = cpha ? 0 : 1; k <= (cpha ? 15 : 16); ++k) {
        const Cycles at{t0.n + static_cast<uint64_t>(k) * half};
        sck = !sck;
        edges_.push_back({at, kSck, sck});
        const bool shift_edge = cpha ? (k % 2 == 0) : (k % 2 == 0 && k < 16);
        if (shift_edge) {
            const int b = 7 - k / 2;
            edges_.push_back({at, kMosi, bit(shift_mosi_, b)});
            edges_.push_back({at, kMiso, bit(shift_miso_, b)});
        }
    }
    edges_.push_back({Cycles{t0.n + 16 * half}, kEnd, false});
}

void Spi0::end_byte(Cycles at) {
    busy_ = false;
    rx_ = shift_miso_;
    reg(SPI0CN) |= SPIF;
    if (log_.size() < kMaxLog) log_.push_back({shift_mosi_, shift_miso_, byte_start_, at});
    cpu_.irq().reevaluate(at);
    if (tx_buf_ && master()) start_byte(at);
}

void Spi0::process(Cycles now) {
    for (;;) {
        if (!edges_.empty() && edges_.front().at <= now) {
            const PinEvent e = edges_.front();
            edges_.pop_front();
            if (e.what == kEnd) end_byte(e.at);
            else drive(e.what, e.level, e.at);
            continue;
        }
        if (!busy_ && tx_buf_ && start_at_ <= now) {
            if (master()) start_byte(start_at_);
            else start_at_ = kNever;
            continue;
        }
        break;
    }
}

void Spi0::reschedule() {
    Cycles next = edges_.empty() ? kNever : edges_.front().at;
    if (!busy_ && tx_buf_) next = std::min(next, start_at_);
    if (next == kNever) cancel();
    else schedule(next);
}

void Spi0::on_event(Cycles now) {
    process(now);
    reschedule();
}

// ---------------------------------------------------------------------------------------
// SFRs

uint8_t Spi0::sfr_read(uint8_t addr, bool) {
    process(now());
    reschedule();
    switch (addr) {
    case SPI0CFG: {
        uint8_t v = bus_.reg(SPI0CFG) & CFG_WRITABLE;
        if (busy_) v |= SPIBSY;
        const uint8_t cn = bus_.reg(SPI0CN);
        const bool nss = ((cn & NSSMD) == NSSMD0 && ports_) ? ports_->signal_level(XbarSignal::Nss, now()) : true;
        if (nss) v |= NSSIN;
        else v |= SLVSEL;
        v |= SRMT | RXBMT;  // master mode (and the unmodelled slave's idle state)
        return v;
    }
    case SPI0DAT: return rx_;
    case SPI0CN: return static_cast<uint8_t>((bus_.reg(SPI0CN) & ~TXBMT) | (tx_buf_ ? 0 : TXBMT));
    default: return bus_.reg(addr);
    }
}

void Spi0::sfr_write(uint8_t addr, uint8_t value) {
    process(now());
    const Cycles t = now();
    switch (addr) {
    case SPI0CFG: {
        const uint8_t old = bus_.reg(SPI0CFG);
        if (busy_ && ((old ^ value) & (CKPHA | CKPOL)))
            m_.warn("spi0", "CKPHA/CKPOL changed during a transfer (DS §23.5: disable SPI0 first)");
        reg(SPI0CFG) = static_cast<uint8_t>((old & ~CFG_WRITABLE) | (value & CFG_WRITABLE));
        if ((bus_.reg(SPI0CN) & SPIEN) && !busy_) drive(kSck, value & CKPOL, t);
        check_modf(t);
        break;
    }
    case SPI0CN: {
        const uint8_t old = bus_.reg(SPI0CN);
        reg(SPI0CN) = static_cast<uint8_t>((value & ~TXBMT) | (tx_buf_ ? 0 : TXBMT));
        if ((value & SPIEN) && !(old & SPIEN)) drive(kSck, bus_.reg(SPI0CFG) & CKPOL, t);
        update_nss(t);
        check_modf(t);
        cpu_.irq().reevaluate(t);
        if (!busy_ && tx_buf_ && master()) start_at_ = Cycles{t.n + 1};
        break;
    }
    case SPI0DAT:
        if (tx_buf_) {
            reg(SPI0CN) |= WCOL;  // the write is ignored, the TX buffer keeps its byte
            ++wcol_;
            cpu_.irq().reevaluate(t);
            break;
        }
        tx_buf_ = value;
        reg(SPI0CN) &= static_cast<uint8_t>(~TXBMT);
        if (!busy_) {
            if (master()) start_at_ = Cycles{t.n + 1};
            else ++slave_ignored_;
        }
        break;
    default: reg(addr) = value; break;
    }
    reschedule();
}

// ---------------------------------------------------------------------------------------
// Waveform and report

void Spi0::attach_waveform(Waveform* w) {
    wave_ = w;
    wave_sck_ = wave_mosi_ = wave_miso_ = wave_nss_ = -1;
    if (!w) return;
    wave_sck_ = w->add_signal("spi0", "sck", 1);
    wave_mosi_ = w->add_signal("spi0", "mosi", 1);
    wave_miso_ = w->add_signal("spi0", "miso", 1);
    wave_nss_ = w->add_signal("spi0", "nss", 1);
    if (levels_[kSck] < 0) levels_[kSck] = (bus_.reg(SPI0CFG) & CKPOL) ? 1 : 0;
    if (levels_[kMosi] < 0) levels_[kMosi] = 1;
    if (levels_[kMiso] < 0) levels_[kMiso] = 1;
    if (wave_sck_ >= 0) w->change(wave_sck_, static_cast<uint64_t>(levels_[kSck]), now());
    if (wave_mosi_ >= 0) w->change(wave_mosi_, static_cast<uint64_t>(levels_[kMosi]), now());
    if (wave_miso_ >= 0) w->change(wave_miso_, static_cast<uint64_t>(levels_[kMiso]), now());
    if (wave_nss_ >= 0) w->change(wave_nss_, 1, now());
}

nlohmann::json Spi0::report() const {
    nlohmann::json t = nlohmann::json::array();
    for (const auto& x : log_)
        t.push_back({{"mosi", x.mosi}, {"miso", x.miso}, {"start_cycle", x.start.n}, {"end_cycle", x.end.n}});
    nlohmann::json r = {{"bytes", log_.size()}, {"wcol", wcol_}, {"modf", modf_}, {"slave_mode_writes", slave_ignored_},
                        {"transfers", t}};
    if (peer_) r["peer"] = {{"model", peer_->model()}, {"transactions", peer_->report()}};
    return r;
}

}  // namespace iss
