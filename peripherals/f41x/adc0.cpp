#include "f41x/adc0.h"
#include "core/device.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "f41x/machine.h"
#include "f41x/ports.h"
#include "f41x/timers.h"

namespace iss {
namespace {
// SFR addresses (DS Table 11.1). Datasheet inconsistency 1 (c8051f41x.md §8): Table 11.2
// prints ADC0MX at 0xC6; it is 0xBB (SFR Def 5.1, the SFR map and SDCC), 0xC6 is ADC0LTH.
using sfr_c8051f41x::ADC0CN;
using sfr_c8051f41x::ADC0CF;
using sfr_c8051f41x::ADC0TK;
using sfr_c8051f41x::ADC0MX;
using sfr_c8051f41x::ADC0L;
using sfr_c8051f41x::ADC0H;
using sfr_c8051f41x::ADC0GTL;
using sfr_c8051f41x::ADC0GTH;
using sfr_c8051f41x::ADC0LTL;
using sfr_c8051f41x::ADC0LTH;
using sfr_c8051f41x::REF0CN;
// Timer control registers read for the split-mode bit (owned by Timers; its backing byte).
using sfr_c8051f41x::TMR2CN;
using sfr_c8051f41x::TMR3CN;
constexpr uint8_t TNSPLIT = 0x08;

// ADC0CN (SFR Def 5.5). Datasheet inconsistency 2: Table 12.1 calls the EOC flag
// "ADC0STA.5"; it is ADC0CN.5 (device.cpp's IRQ table uses 0xE8/0x20).
constexpr uint8_t AD0EN = 0x80, BURSTEN = 0x40, AD0INT = 0x20, AD0BUSY = 0x10, AD0WINT = 0x08,
                  AD0LJST = 0x04, AD0CM_MASK = 0x03;
// ADC0CF (SFR Def 5.2): AD0SC = bits 7:3, AD0RPT = bits 2:1; bit 0 is not used by the model.
constexpr unsigned AD0SC_SHIFT = 3, AD0RPT_SHIFT = 1;
constexpr uint8_t AD0RPT_MASK = 0x03;
// ADC0TK (SFR Def 5.6, reset 0xFF): AD0PWR = bits 7:4, AD0TM = bits 3:2, AD0TK = bits 1:0.
// Datasheet inconsistency 9: ADC0TK is marked "bit addressable"; at 0xBA it is not (only
// 0x?0/0x?8 are), and the core's bit addressing follows the address rule.
constexpr unsigned AD0PWR_SHIFT = 4, AD0TM_SHIFT = 2;
constexpr uint8_t AD0TM_MASK = 0x03, AD0TK_MASK = 0x03;
[[maybe_unused]] constexpr uint8_t AD0TM_RESERVED = 0, AD0TM_POST = 1, AD0TM_PRE = 2, AD0TM_DUAL = 3;
constexpr uint8_t ADC0MX_MASK = 0x1F;
// REF0CN (SFR Def 7.1), as used by Silicon Labs' F41x_ADC0_ExternalInput.c (REF0CN = 0x13:
// "on-chip VREF = 2.2 V and buffer"). BIASE is not required by the model: the F41x enables
// the analog bias automatically for the blocks that need it [inference].
[[maybe_unused]] constexpr uint8_t REFBE = 0x01, BIASE = 0x02, TEMPE = 0x04, REFSL = 0x08, REFLV = 0x10;
// The VREF pin when neither VDD nor the internal buffer is the reference: P1.2 [inference
// from DS §7, "P1.2 should be configured as analog and skipped" for an external VREF].
constexpr unsigned kVrefPort = 1, kVrefPin = 2;
// CNVSTR is P0.6 (DS §5, c8051f41x.md §5.1).
constexpr unsigned kCnvstrPort = 0, kCnvstrPin = 6;

constexpr unsigned kCodeFullScale = 4096, kCodeMax = 4095;
constexpr unsigned kConvertSarClocks = 13, kConvertExtraFclk = 2, kTrackExtraFclk = 2;
constexpr unsigned kRepeat[4] = {1, 4, 8, 16};
constexpr unsigned kPinChannels = 0x18;  // 00000-10111: P0.0..P2.7

std::string channel_name(unsigned ch) {
    if (ch < kPinChannels) return fmt::format("P{}.{}", ch / 8, ch % 8);
    if (ch == Adc0::kChannelTemp) return "TEMP";
    if (ch == Adc0::kChannelVdd) return "VDD";
    return fmt::format("GND{:02X}", ch);
}

// P2.3-P2.6 are reserved on the F411 (they are not bonded out).
bool reserved_on_f411(unsigned ch) { return ch >= 0x13 && ch <= 0x16; }
}  // namespace

Adc0::Adc0(Machine& m) : Peripheral(m, "adc0") {
    claim({ADC0CN, ADC0CF, ADC0TK, ADC0MX, ADC0L, ADC0H, ADC0GTL, ADC0GTH, ADC0LTL, ADC0LTH, REF0CN});
}

void Adc0::connect() {
    ports_ = m_.find<Ports>();
    timers_ = m_.find<Timers>();
}

void Adc0::on_reset(ResetCause) {
    cancel();
    busy_ = false;
    burst_ = false;
    accum_ = 0;
    in_set_ = 0;
    last_start_ = kNever;
    // Listeners registered with Timers and Ports stay: they check the mode on every call.
}

void Adc0::warn(const std::string& message) { m_.warn("adc0", message); }

Adc0::StartSource Adc0::start_source() const {
    return static_cast<StartSource>(bus_.reg(ADC0CN) & AD0CM_MASK);
}

uint8_t Adc0::sfr_read(uint8_t addr, bool) {
    catch_up(now());
    if (addr == ADC0CN)
        return static_cast<uint8_t>((reg(ADC0CN) & ~AD0BUSY) | (busy_ ? AD0BUSY : 0));
    return reg(addr);
}

void Adc0::sfr_write(uint8_t addr, uint8_t value) {
    catch_up(now());
    switch (addr) {
    case ADC0CN: {
        const uint8_t old = reg(ADC0CN);
        // Turning the ADC off (not in burst mode, where AD0EN only sets the idle power
        // state) aborts a conversion in progress and the partial set.
        if ((old & AD0EN) && !(value & AD0EN) && !(value & BURSTEN) && busy_) {
            warn("AD0EN cleared during a conversion: the conversion is aborted");
            busy_ = false;
            accum_ = 0;
            in_set_ = 0;
            cancel();
        }
        reg(ADC0CN) = static_cast<uint8_t>((value & ~AD0BUSY) | (busy_ ? AD0BUSY : 0));
        // AD0BUSY is a start only with AD0CM = 00. Writing 1 while a conversion is in
        // progress is ignored (DS: AD0BUSY reads 1 until the end; a read-modify-write of
        // ADC0CN, e.g. CLR AD0INT, writes that 1 back and must not restart anything).
        if ((value & AD0BUSY) && start_source() == StartSource::Busy && !(old & AD0BUSY)) start(now());
        ensure_start_listener();
        break;
    }
    case ADC0MX:
        // Still tracking: the new input is the one sampled.
        if (busy_ && now() < sample_at_) channel_ = value & ADC0MX_MASK;
        reg(addr) = value & ADC0MX_MASK;
        break;
    default: reg(addr) = value; break;
    }
}

void Adc0::ensure_start_listener() {
    const uint8_t cn = reg(ADC0CN);
    if (!(cn & (AD0EN | BURSTEN))) return;
    const StartSource s = start_source();
    if (s == StartSource::Timer2 || s == StartSource::Timer3) {
        const unsigned timer = s == StartSource::Timer2 ? 2 : 3;
        bool& done = timer_listener_[timer - 2];
        if (done) return;
        done = true;
        if (timers_) {
            timers_->add_overflow_listener(timer, [this](unsigned n, bool low, Cycles at) { on_timer_overflow(n, low, at); });
        } else {
            warn("ADC0 start on a timer overflow, but the machine has no Timers block");
        }
    } else if (s == StartSource::Cnvstr && !cnvstr_listener_) {
        cnvstr_listener_ = true;
        if (ports_) {
            cnvstr_level_ = ports_->pin_level(kCnvstrPort, kCnvstrPin, now());
            ports_->add_pin_listener([this](PinRef pin, bool level, Cycles at) {
                if (pin.port == kCnvstrPort && pin.pin == kCnvstrPin) on_cnvstr(level, at);
            });
        } else {
            warn("ADC0 start on CNVSTR, but the machine has no Ports block");
        }
    }
}

void Adc0::on_timer_overflow(unsigned timer, bool low_byte, Cycles at) {
    const uint8_t cn = bus_.reg(ADC0CN);
    if (!(cn & (AD0EN | BURSTEN))) return;
    const StartSource want = timer == 2 ? StartSource::Timer2 : StartSource::Timer3;
    if (start_source() != want) return;
    // Split 8-bit mode: the low byte's overflow starts ADC0; 16-bit mode: the (high byte)
    // overflow of the whole timer (c8051f41x.md §5.1 and §5.3).
    const bool split = bus_.reg(timer == 2 ? TMR2CN : TMR3CN) & TNSPLIT;
    if (low_byte != split) return;
    start(at);
}

void Adc0::on_cnvstr(bool level, Cycles at) {
    const bool rising = level && !cnvstr_level_;
    cnvstr_level_ = level;
    if (!rising || start_source() != StartSource::Cnvstr) return;
    if (!(bus_.reg(ADC0CN) & (AD0EN | BURSTEN))) return;
    start(at);
}

void Adc0::start(Cycles at) {
    catch_up(at);
    const uint8_t cn = reg(ADC0CN);
    const bool burst = cn & BURSTEN;
    if (!burst && !(cn & AD0EN)) {
        warn("ADC0 convert start with AD0EN = 0 (and BURSTEN = 0): ignored");
        ++ignored_starts_;
        return;
    }
    if (busy_) {
        warn("ADC0 convert start while a conversion is in progress: ignored");
        ++ignored_starts_;
        return;
    }
    if (burst && last_start_ != kNever && at >= last_start_ && (at - last_start_).n < kAdcBurstMinStartSpacing)
        warn("ADC0 burst-mode convert starts closer than 4 SYSCLK periods (DS §5, burst mode)");
    last_start_ = at;
    burst_ = burst;
    if (burst) {
        // A burst runs a whole set: it starts a new accumulation.
        burst_start_ = at;
        burst_index_ = 0;
        burst_offset_s_ = 0;
        accum_ = 0;
        in_set_ = 0;
    }
    busy_ = true;
    reg(ADC0CN) |= AD0BUSY;
    plan_conversion(at);
    schedule(end_at_);
}

void Adc0::plan_conversion(Cycles at) {
    channel_ = reg(ADC0MX) & ADC0MX_MASK;
    const uint8_t tk = reg(ADC0TK);
    const unsigned sc = reg(ADC0CF) >> AD0SC_SHIFT;
    uint8_t tm = (tk >> AD0TM_SHIFT) & AD0TM_MASK;
    if (tm == AD0TM_RESERVED) {
        warn("ADC0TK.AD0TM = 00 is reserved: modelled as dual-tracking");
        tm = AD0TM_DUAL;
    }
    const unsigned track_sar = 2u << (tk & AD0TK_MASK);  // 2, 4, 8, 16 SAR clocks
    if (!burst_) {
        // Everything in SYSCLK cycles: FCLK = SYSCLK, one SAR clock = AD0SC + 1 cycles.
        const uint64_t sar = sc + 1;
        if (m_.clock().hz() / static_cast<double>(sar) > kAdcSarMaxHz * (1 + 1e-9))
            warn(fmt::format("ADC0 SAR clock {:.3f} MHz is above the 3 MHz maximum (AD0SC = {})",
                             m_.clock().hz() / static_cast<double>(sar) / 1e6, sc));
        const uint64_t track = tm == AD0TM_PRE ? 0 : track_sar * sar + kTrackExtraFclk;
        if (tm != AD0TM_PRE && m_.clock().seconds(at + Cycles{track}) - m_.clock().seconds(at) < kAdcMinTrackSeconds * (1 - 1e-9))
            warn("ADC0 post-tracking time is below the 1 us minimum acquisition time");
        sample_at_ = at + Cycles{track};
        end_at_ = sample_at_ + Cycles{kConvertSarClocks * sar + kConvertExtraFclk};
        return;
    }
    // Burst mode: self-timed on the burst oscillator, so the times are in seconds. The
    // first conversion waits the power-up time when the ADC idles powered down (AD0EN = 0)
    // and tracks unless pre-tracking (which tracks during power-up / before the start);
    // every later conversion of the burst tracks for AD0TK first [inference from DS
    // §5, burst-mode tracking figure].
    const double fclk = 1.0 / kAdcBurstClockHz;
    const double sar = (sc + 1) * fclk;
    if (1.0 / sar > kAdcSarMaxHz * (1 + 1e-9))
        warn(fmt::format("ADC0 burst SAR clock {:.3f} MHz is above the 3 MHz maximum (AD0SC = {})",
                         1.0 / sar / 1e6, sc));
    const double track = track_sar * sar + kTrackExtraFclk * fclk;
    double t = burst_offset_s_;
    if (burst_index_ == 0) {
        if (!(reg(ADC0CN) & AD0EN)) t += ((tk >> AD0PWR_SHIFT) + 1) * kAdcPowerUpStepSeconds;
        if (tm != AD0TM_PRE) t += track;
    } else {
        t += track;
    }
    const double sample = t;
    t += kConvertSarClocks * sar + kConvertExtraFclk * fclk;
    burst_offset_s_ = t;
    sample_at_ = burst_start_ + m_.clock().cycles_for(sample);
    end_at_ = burst_start_ + m_.clock().cycles_for(t);
}

void Adc0::catch_up(Cycles t) {
    if (!busy_ || end_at_ > t) return;
    while (busy_ && end_at_ <= t) finish_conversion();
    if (busy_) schedule(end_at_);
    else cancel();
}

void Adc0::on_event(Cycles now) { catch_up(now); }

void Adc0::finish_conversion() {
    const uint16_t code = convert_code(channel_, sample_at_);
    ++conversions_;
    ++per_channel_[channel_];
    accum_ += code;
    ++in_set_;
    const unsigned rpt = kRepeat[(reg(ADC0CF) >> AD0RPT_SHIFT) & AD0RPT_MASK];
    const Cycles end = end_at_;
    if (in_set_ >= rpt) {
        finish_set(end);
        busy_ = false;
    } else if (burst_) {
        ++burst_index_;
        plan_conversion(end);
    } else {
        busy_ = false;  // the next conversion of the set needs its own convert start
    }
    if (!busy_) reg(ADC0CN) &= static_cast<uint8_t>(~AD0BUSY);
}

void Adc0::finish_set(Cycles at) {
    const uint8_t cn = reg(ADC0CN);
    const unsigned rpt = kRepeat[(reg(ADC0CF) >> AD0RPT_SHIFT) & AD0RPT_MASK];
    uint16_t word;
    if (rpt == 1) {
        // Left-justified: the 12 bits in the top of ADC0H:ADC0L, low nibble 0.
        word = static_cast<uint16_t>((cn & AD0LJST) ? accum_ << 4 : accum_);
    } else {
        // Accumulated sums are right-justified only (DS §5); the model ignores AD0LJST.
        if (cn & AD0LJST) warn("ADC0 repeat count > 1 with AD0LJST = 1: the sum is given right-justified");
        word = static_cast<uint16_t>(accum_);
    }
    accum_ = 0;
    in_set_ = 0;
    ++sets_;
    reg(ADC0H) = static_cast<uint8_t>(word >> 8);
    reg(ADC0L) = static_cast<uint8_t>(word);
    uint8_t flags = AD0INT;
    // Window detector (DS §5, Fig 5.7/5.8): with ADC0GT < ADC0LT the flag means
    // "inside", ADC0GT < x < ADC0LT; otherwise "outside", x > ADC0GT or x < ADC0LT. Both
    // comparisons are strict, on the word as presented (justified / accumulated). The
    // reset values (GT = 0xFFFF, LT = 0) can never match.
    const unsigned gt = static_cast<unsigned>(reg(ADC0GTH) << 8 | reg(ADC0GTL));
    const unsigned lt = static_cast<unsigned>(reg(ADC0LTH) << 8 | reg(ADC0LTL));
    const bool hit = gt < lt ? (word > gt && word < lt) : (word > gt || word < lt);
    if (hit) flags |= AD0WINT;
    reg(ADC0CN) |= flags;
    cpu_.irq().reevaluate(at);
}

double Adc0::vref_volts(Cycles at) {
    const uint8_t ref = reg(REF0CN);
    if (ref & REFSL) return m_.board().vdd_volts();
    if (ref & REFBE) return (ref & REFLV) ? kVref22 : kVref15;
    const double v = m_.board().analog_voltage(kVrefPort, kVrefPin, at);
    if (v <= 0)
        warn("ADC0 reference is the VREF pin (REF0CN.REFSL = 0, REFBE = 0) and nothing drives it: 0 V");
    return v;
}

uint16_t Adc0::convert_code(unsigned channel, Cycles at) {
    double vin = 0;
    if (channel < kPinChannels) {
        const unsigned port = channel / 8, pin = channel % 8;
        if (reserved_on_f411(channel)) {
            warn(fmt::format("ADC0MX selects P{}.{}, which is reserved on the C8051F411: converts 0", port, pin));
            return 0;
        }
        if (!(digital_pin_warned_ & (1u << channel))) {
            if (ports_ && !ports_->is_analog(port, pin)) {
                digital_pin_warned_ |= 1u << channel;
                warn(fmt::format("ADC0 input P{}.{} is a digital pin (PnMDIN bit = 1)", port, pin));
            }
        }
        vin = m_.board().analog_voltage(port, pin, at);
    } else if (channel == kChannelTemp) {
        if (reg(REF0CN) & TEMPE) {
            vin = kTempSensorOffsetVolts + kTempSensorVoltsPerDegC * m_.board().temperature_c();
        } else {
            warn("ADC0 converts the temperature sensor with REF0CN.TEMPE = 0: reads 0");
        }
    } else if (channel == kChannelVdd) {
        vin = m_.board().vdd_volts();
    }
    const double vref = vref_volts(at);
    if (vin <= 0) return 0;
    if (vref <= 0) return kCodeMax;
    const double code = std::round(vin / vref * kCodeFullScale);
    return static_cast<uint16_t>(std::clamp(code, 0.0, static_cast<double>(kCodeMax)));
}

nlohmann::json Adc0::report() const {
    nlohmann::json ch = nlohmann::json::object();
    for (unsigned i = 0; i < kChannelCount; ++i)
        if (per_channel_[i]) ch[channel_name(i)] = per_channel_[i];
    return {{"conversions", conversions_}, {"sets", sets_}, {"ignored_starts", ignored_starts_}, {"per_channel", ch}};
}


}  // namespace iss
