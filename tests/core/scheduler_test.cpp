// The scheduler: the earliest deadline, the order in which due clients run, and clients
// scheduling each other from their events (passes over the armed clients only).
#include <gtest/gtest.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/scheduler.h"

namespace iss::test {
namespace {

struct Client : SchedulerClient {
    std::string name;
    std::vector<std::string>* log = nullptr;
    std::function<void(Cycles)> then;
    void on_event(Cycles now) override {
        log->push_back(name + "@" + std::to_string(now.n));
        if (then) then(now);
    }
};

struct Clients {
    explicit Clients(unsigned n) {
        for (unsigned i = 0; i < n; ++i) {
            auto c = std::make_unique<Client>();
            c->name = std::to_string(i);
            c->log = &log;
            EXPECT_EQ(s.add(c.get()), i);
            all.push_back(std::move(c));
        }
    }
    Client& operator[](unsigned i) { return *all[i]; }
    Scheduler s;
    std::vector<std::unique_ptr<Client>> all;
    std::vector<std::string> log;
};

TEST(Scheduler, NextIsTheEarliestArmedTime) {
    Clients c(4);
    EXPECT_EQ(c.s.next(), kNever);
    c.s.schedule(2, Cycles{50});
    c.s.schedule(1, Cycles{30});
    c.s.schedule(3, Cycles{40});
    EXPECT_EQ(c.s.next(), Cycles{30});
    c.s.schedule(1, Cycles{45});  // the earliest moves later: the next one takes over
    EXPECT_EQ(c.s.next(), Cycles{40});
    c.s.cancel(3);
    EXPECT_EQ(c.s.next(), Cycles{45});
    EXPECT_EQ(c.s.next_except(1), Cycles{50});
    EXPECT_EQ(c.s.scheduled(3), kNever);
    c.s.poke();
    EXPECT_EQ(c.s.next(), Cycles{0});
    c.s.schedule(0, Cycles{20});
    EXPECT_EQ(c.s.next(), Cycles{0}) << "a poke holds until run_due";
    c.s.run_due(Cycles{10});
    EXPECT_TRUE(c.log.empty());
    EXPECT_EQ(c.s.next(), Cycles{20});
}

TEST(Scheduler, DueClientsRunInOrderAndOnlyOnce) {
    Clients c(5);
    c.s.schedule(3, Cycles{7});
    c.s.schedule(0, Cycles{9});
    c.s.schedule(4, Cycles{12});
    c.s.schedule(1, Cycles{10});
    c.s.run_due(Cycles{10});
    EXPECT_EQ(c.log, (std::vector<std::string>{"0@10", "1@10", "3@10"}));
    EXPECT_EQ(c.s.scheduled(0), kNever) << "a client that ran is disarmed";
    EXPECT_EQ(c.s.next(), Cycles{12});
    c.log.clear();
    c.s.run_due(Cycles{11});
    EXPECT_TRUE(c.log.empty());
}

TEST(Scheduler, ClientsMadeDueByAnEventRunInTheSameCall) {
    Clients c(4);
    // 1 makes 3 (behind it) and 0 (before it) due; 3 makes itself due once more.
    c[1].then = [&](Cycles now) {
        c.s.schedule(3, now);
        c.s.schedule(0, Cycles{now.n - 1});
        c.s.schedule(1, Cycles{100});
    };
    int again = 1;
    c[3].then = [&](Cycles now) {
        if (again--) c.s.schedule(3, now);
        else c.s.schedule(2, Cycles{60});
    };
    c.s.schedule(1, Cycles{5});
    c.s.schedule(2, Cycles{50});
    c.s.run_due(Cycles{5});
    // The first pass: 1, then 3 behind it; the second: 0 and 3 again; nothing after.
    EXPECT_EQ(c.log, (std::vector<std::string>{"1@5", "3@5", "0@5", "3@5"}));
    EXPECT_EQ(c.s.next(), Cycles{60});
    EXPECT_EQ(c.s.scheduled(1), Cycles{100});
}

TEST(Scheduler, ManyClientsAcrossWords) {
    // The armed set is one bit per client, 64 a word: ids 63, 64 and 130.
    Clients c(131);
    c.s.schedule(130, Cycles{3});
    c.s.schedule(64, Cycles{4});
    c.s.schedule(63, Cycles{5});
    EXPECT_EQ(c.s.next(), Cycles{3});
    c[63].then = [&](Cycles now) { c.s.schedule(129, now); };
    c.s.run_due(Cycles{4});
    EXPECT_EQ(c.log, (std::vector<std::string>{"64@4", "130@4"}));
    EXPECT_EQ(c.s.next(), Cycles{5});
    c.log.clear();
    c.s.run_due(Cycles{5});
    EXPECT_EQ(c.log, (std::vector<std::string>{"63@5", "129@5"})) << "129 armed by 63 runs in the same pass";
    EXPECT_EQ(c.s.next(), kNever);
    EXPECT_EQ(c.s.next_except(0), kNever);
}

}  // namespace
}  // namespace iss::test
