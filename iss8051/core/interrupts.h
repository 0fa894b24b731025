// The interrupt controller: two priority levels, the sources of the device's table,
// sampled at instruction boundaries. A request becomes serviceable kRecognitionClocks
// after it is raised, which with the 5-clock LCALL gives the datasheet's minimum response
// of 7 clocks (F41x §12.3: 1 to detect, 1 to finish a single-clock instruction, 5 for the
// LCALL). After RETI at least one more instruction runs before the next vector.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "core/cycles.h"
#include "core/device.h"
#include "core/scheduler.h"
#include "core/sfr_bus.h"

namespace iss {

class InterruptController : public SfrDevice, public SchedulerClient {
public:
    static constexpr uint64_t kRecognitionClocks = 2;

    InterruptController(const DeviceConfig& dev, SfrBus& bus, Scheduler& sched, const Cycles& now);

    // Called after reset: no ISR in service, no pending request times.
    void reset();

    // Request lines, for sources whose condition lives in a peripheral.
    void set_line(unsigned source, bool level);
    // As above, with the time the line changed (an event earlier than the boundary).
    void set_line(unsigned source, bool level, Cycles at);
    // Re-reads flags and enables; peripherals call it after changing a flag bit. A
    // peripheral that raised a flag at an event time earlier than the current boundary
    // passes that time, so that the latency is counted from the event.
    void reevaluate();
    void reevaluate(Cycles raised_at);

    // EA and the source's enable bit are both set.
    bool source_enabled(unsigned source) const;
    // Called after every write to an enable register (peripherals that only need events
    // while their interrupt is enabled reschedule then).
    void add_enable_listener(std::function<void()> fn) { enable_listeners_.push_back(std::move(fn)); }
    // Told whenever a source's request (flag or line) changes, with the time (--vcd).
    void set_request_observer(std::function<void(unsigned, bool, Cycles)> fn) { request_observer_ = std::move(fn); }
    // Index of a source by its name in the device table (for peripherals), or -1.
    int find_source(std::string_view name) const;

    // At an instruction boundary: the source to vector to now, or -1.
    int ready(Cycles boundary) const;
    // The CPU vectors to `source`: marks it in service, clears hardware-cleared flags.
    uint16_t acknowledge(unsigned source);
    void on_reti();
    // After RETI one more instruction must run before the next vector: true once.
    bool consume_hold() { bool h = hold_; hold_ = false; return h; }
    bool holding() const { return hold_; }
    // One instruction must run before the next vector (Cpu::settle, after it vectors).
    void hold_once() { hold_ = true; }

    int in_service_level() const { return depth_ == 0 ? -1 : levels_[depth_ - 1]; }
    unsigned depth() const { return depth_; }
    std::span<const IrqSourceDef> sources() const { return dev_.irqs; }
    uint64_t count(unsigned source) const { return counts_[source]; }

    uint8_t sfr_read(uint8_t addr, bool rmw) override;
    void sfr_write(uint8_t addr, uint8_t value) override;
    void on_event(Cycles now) override;
    // The request this controller's event found serviceable since the last call, if any:
    // the core looks again at the next boundary unless it vectored (Cpu::service).
    bool take_look() {
        const bool l = look_;
        look_ = false;
        return l;
    }

private:
    bool requested(unsigned s) const;
    bool enabled(unsigned s) const;
    int priority(unsigned s) const;

    const DeviceConfig& dev_;
    SfrBus& bus_;
    Scheduler& sched_;
    const Cycles& now_;
    Scheduler::Id id_;
    // The source table as bit tests on the SFR storage, for reevaluate() (one bit per
    // source: at most 32 sources).
    struct Bits {
        uint8_t flag, flag_mask;  // flag_mask 0: a request line only
        uint8_t enable, enable_mask;
        uint8_t priority, priority_mask;
    };
    std::vector<Bits> bits_;
    // The flag bits for reevaluate(), by flag register: for each register with a flag,
    // the sources requested by each value of its flag bits (flag_table_[256 * k + (value
    // & mask)] for the k-th register), so a re-evaluation is one load, one AND and one
    // table look-up per flag register.
    struct FlagReg {
        uint8_t reg, mask;  // storage index; every source's flag bits in it
    };
    std::vector<FlagReg> flag_regs_;
    std::vector<uint32_t> flag_table_;
    // The enabled and high-priority sources: the enable and priority registers belong to
    // this controller (sfr_write), so they are decoded on their writes and on reset.
    void decode_enables();
    uint32_t enabled_ = 0, high_ = 0;
    uint32_t lines_ = 0;
    uint32_t was_requested_ = 0;
    std::vector<Cycles> raised_at_;
    std::vector<uint64_t> counts_;
    int best_ = -1;
    Cycles best_at_ = kNever;
    int levels_[2] = {-1, -1};
    unsigned depth_ = 0;
    bool hold_ = false;
    bool look_ = false;  // see take_look
    Cycles raised_override_ = kNever;
    std::vector<std::function<void()>> enable_listeners_;
    std::function<void(unsigned, bool, Cycles)> request_observer_;
};

}  // namespace iss
