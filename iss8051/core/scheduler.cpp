#include "core/scheduler.h"

namespace iss {

Scheduler::Id Scheduler::add(SchedulerClient* client) {
    clients_.push_back(client);
    at_.push_back(kNever);
    if (armed_.size() * 64 < clients_.size()) armed_.push_back(0);
    return static_cast<Id>(clients_.size() - 1);
}

void Scheduler::recompute() {
    Cycles n = kNever;
    for (size_t wi = 0; wi < armed_.size(); ++wi)
        for (uint64_t m = armed_[wi]; m; m &= m - 1) {
            const Cycles t = at_[wi * 64 + static_cast<unsigned>(std::countr_zero(m))];
            n = t < n ? t : n;
        }
    next_ = poked_ ? Cycles{0} : n;
}

Cycles Scheduler::next_except(Id id) const {
    Cycles n = kNever;
    for (size_t wi = 0; wi < armed_.size(); ++wi)
        for (uint64_t m = armed_[wi]; m; m &= m - 1) {
            const Id i = static_cast<Id>(wi * 64 + static_cast<unsigned>(std::countr_zero(m)));
            if (i != id && at_[i] < n) n = at_[i];
        }
    return n;
}

void Scheduler::run_due(Cycles now) {
    poked_ = false;
    running_ = true;
    running_now_ = now;
    // A pass runs every due client in index order; a client may schedule another one as a
    // side effect, and one already passed that becomes due needs another pass (rerun_).
    // A pass after which nothing new is due would run nothing: it is skipped.
    do {
        rerun_ = false;
        for_armed([&](Id i) {
            if (at_[i] <= now) {
                at_[i] = kNever;
                armed_[i >> 6] &= ~(uint64_t{1} << (i & 63));
                clients_[i]->on_event(now);
            }
        });
    } while (rerun_);
    running_ = false;
    recompute();
}

}  // namespace iss
