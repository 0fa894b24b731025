// Event scheduling: every peripheral says when its next event is; the core runs
// instructions until the earliest one, then the due clients run. A client that has
// nothing scheduled costs nothing per instruction, and nothing in run_due() either: the
// scheduler keeps a bit per client with a time (armed), and its scans (the due clients,
// the next deadline) visit only those.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/cycles.h"

namespace iss {

class SchedulerClient {
public:
    virtual ~SchedulerClient() = default;
    virtual void on_event(Cycles now) = 0;
};

class Scheduler {
public:
    using Id = uint32_t;

    Id add(SchedulerClient* client);
    // Replaces the client's previous time (kNever: none).
    void schedule(Id id, Cycles at) {
        const Cycles old = at_[id];
        if (at == old) return;
        at_[id] = at;
        uint64_t& w = armed_[id >> 6];
        const uint64_t bit = uint64_t{1} << (id & 63);
        if (at == kNever) w &= ~bit;
        else w |= bit;
        if (running_) {
            // run_due() recomputes next_ when it is done; it must pass again when a
            // client it has already visited becomes due.
            if (at <= running_now_) rerun_ = true;
            return;
        }
        if (at < next_) next_ = at;
        // A later time: next_ can only move if this entry held it (outside run_due next_
        // is the earliest entry, or 0 while poked).
        else if (old <= next_) recompute();
    }
    void cancel(Id id) { schedule(id, kNever); }
    Cycles next() const { return next_; }
    Cycles scheduled(Id id) const { return at_[id]; }
    // The earliest time of every client but one.
    Cycles next_except(Id id) const;

    // Runs every client whose time is <= now (a client may reschedule itself or others),
    // in the order the clients were added, as passes over the clients until none is due.
    void run_due(Cycles now);
    // Forces the core to call back at the next instruction boundary.
    void poke() { poked_ = true; next_ = Cycles{0}; }
    void recompute();

private:
    // The armed clients in index order: f(id) for each; f may arm or disarm any client
    // (the word is read again after each call, so a client armed behind the current one
    // is visited in the same pass, as a plain scan of every client would).
    template <class F> void for_armed(F&& f) {
        for (size_t wi = 0; wi < armed_.size(); ++wi) {
            for (uint64_t m = armed_[wi]; m;) {
                const unsigned b = static_cast<unsigned>(std::countr_zero(m));
                f(static_cast<Id>(wi * 64 + b));
                m = b == 63 ? 0 : armed_[wi] & (~uint64_t{0} << (b + 1));
            }
        }
    }

    std::vector<SchedulerClient*> clients_;
    std::vector<Cycles> at_;
    std::vector<uint64_t> armed_;  // bit id: at_[id] != kNever
    Cycles next_ = kNever;
    Cycles running_now_{0};
    bool poked_ = false;
    bool running_ = false;
    bool rerun_ = false;
};

}  // namespace iss
