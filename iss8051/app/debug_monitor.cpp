// `iss8051 debug IMAGE`: an interactive monitor (docs/DEBUGGING.md) on the same machine and
// board as `run`: breakpoints on addresses, functions and C lines, instruction and line
// steps, step over calls, registers, memory, C variables, watches, the call chain. Commands
// from stdin, or from --script FILE (one per line, echoed with "(iss) ", for scripted
// sessions).
#include <cctype>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "app/debug_session.h"
#include "app/exit_status.h"
#include "audit/disasm.h"
#include "f41x/uart0.h"
#include "io/input_error.h"

namespace iss {
namespace {

struct Watch {
    std::string name;
    Space space;
    uint16_t addr, size;
    std::vector<uint8_t> last;
};

class Monitor {
public:
    explicit Monitor(const DebugArgs& a)
        : a_(a), m_(DeviceKind::C8051F411), syms_(SymbolTable::load(a.image)), names_(syms_.symbolizer()) {
        load_debug_image(m_, a.image);
        board_ = attach_board(m_, a, syms_, a.image);
    }

    // Returns false on quit.
    bool command(const std::string& line) {
        std::istringstream in(line);
        std::string cmd;
        if (!(in >> cmd) || cmd[0] == '#') return true;
        std::vector<std::string> args;
        for (std::string s; in >> s;) args.push_back(s);
        try {
            if (cmd == "q" || cmd == "quit") return false;
            if (cmd == "b" || cmd == "break") add_break(args.at(0));
            else if (cmd == "d" || cmd == "delete") delete_break(args.at(0));
            else if (cmd == "c" || cmd == "continue" || cmd == "run") go(~0ULL);
            else if (cmd == "si" || cmd == "stepi") stepi(args.empty() ? 1 : std::stoul(args[0]));
            else if (cmd == "s" || cmd == "step") step_line(false);
            else if (cmd == "n" || cmd == "next") step_line(true);
            else if (cmd == "finish") finish();
            else if (cmd == "regs" || cmd == "r") regs();
            else if (cmd == "x") examine(args.at(0), parse_num(args.at(1)), args.size() > 2 ? parse_num(args[2]) : 16);
            else if (cmd == "p" || cmd == "print") print_var(args.at(0));
            else if (cmd == "watch") add_watch(args.at(0));
            else if (cmd == "where" || cmd == "bt") where();
            else if (cmd == "uart") until_packet();
            else if (cmd == "help") help();
            else fmt::print("unknown command '{}' (help)\n", cmd);
        } catch (const std::out_of_range&) {
            fmt::print("{}: missing argument (help)\n", cmd);
        } catch (const std::exception& e) {
            fmt::print("{}: {}\n", cmd, e.what());
        }
        std::fflush(stdout);
        return true;
    }

private:
    static uint32_t parse_num(const std::string& s) { return static_cast<uint32_t>(std::stoul(s, nullptr, 0)); }

    std::string location(uint16_t pc) const { return code_location(syms_, pc); }
    void show_pc() const {
        const Cpu& c = m_.cpu();
        const auto d = disassemble(c.code(), c.pc(), m_.device(), names_);
        fmt::print("{}  {}\n", location(c.pc()), d.text);
    }

    uint16_t resolve(const std::string& loc) const {
        if (!loc.empty() && std::isdigit(static_cast<unsigned char>(loc[0]))) {
            const auto colon = loc.find(':');
            if (colon == std::string::npos) return static_cast<uint16_t>(parse_num(loc));
        }
        if (const auto colon = loc.find(':'); colon != std::string::npos) {
            const auto a = syms_.address_of_line(loc.substr(0, colon), parse_num(loc.substr(colon + 1)));
            if (!a) throw std::runtime_error(fmt::format("no code for line {}", loc));
            return *a;
        }
        const Function* f = syms_.find_function(loc);
        if (!f) throw std::runtime_error(fmt::format("no function '{}'", loc));
        // Past SDCC's prologue to the first C line after the entry, where the arguments are in place.
        const auto entry = syms_.line_at(f->start);
        for (const auto& l : syms_.c_lines())
            if (l.addr > f->start && l.addr < f->end && (!entry || l.line != entry->line)) return l.addr;
        return f->start;
    }

    void add_break(const std::string& loc) {
        const uint16_t a = resolve(loc);
        breaks_[++next_id_] = a;
        fmt::print("Breakpoint {} at {}\n", next_id_, location(a));
    }
    void delete_break(const std::string& id) {
        if (!breaks_.erase(std::stoi(id))) throw std::runtime_error("no such breakpoint");
    }

    void add_watch(const std::string& what) {
        Watch w;
        if (const Variable* v = syms_.find_variable(what)) {
            w = {what, v->space, v->addr, static_cast<uint16_t>(v->size ? v->size : 1), {}};
        } else if (what.starts_with("xram:") || what.starts_with("iram:")) {
            w = {what, what[0] == 'x' ? Space::Xdata : Space::Idata, static_cast<uint16_t>(parse_num(what.substr(5))), 1, {}};
        } else {
            throw std::runtime_error(fmt::format("no variable '{}' (or xram:ADDR, iram:ADDR)", what));
        }
        w.last = bytes(w.space, w.addr, w.size);
        fmt::print("Watch {}: {} bytes at {} 0x{:04X}\n", w.name, w.size, space_name(w.space), w.addr);
        watches_.push_back(std::move(w));
    }

    std::vector<uint8_t> bytes(Space s, uint16_t addr, uint16_t n) {
        std::vector<uint8_t> out;
        Cpu& c = m_.cpu();
        for (uint16_t i = 0; i < n; ++i) {
            const uint16_t a = static_cast<uint16_t>(addr + i);
            switch (s) {
            case Space::Xdata: case Space::Pdata: out.push_back(a < c.xram().size() ? c.xram()[a] : 0); break;
            case Space::Code: out.push_back(a < c.code().size() ? c.code()[a] : 0xFF); break;
            case Space::Sfr: out.push_back(c.read_direct(static_cast<uint8_t>(a | 0x80))); break;
            default: out.push_back(c.iram()[a & 0xFF]); break;
            }
        }
        return out;
    }

    // One instruction; true when a watch changed.
    bool one() {
        m_.cpu().step();
        bool hit = false;
        for (auto& w : watches_) {
            auto now = bytes(w.space, w.addr, w.size);
            if (now != w.last) {
                fmt::print("Watch {}: {} -> {}\n", w.name, hex(w.last), hex(now));
                w.last = std::move(now);
                hit = true;
            }
        }
        return hit;
    }
    static std::string hex(const std::vector<uint8_t>& v) {
        std::string s;
        for (auto b : v) s += fmt::format("{}{:02X}", s.empty() ? "" : " ", b);
        return s;
    }
    bool at_break() const {
        for (const auto& [id, a] : breaks_)
            if (a == m_.cpu().pc()) return true;
        return false;
    }

    // Runs until a breakpoint, a watch, `until` returns true, or the cycle limit.
    template <class Until>
    void run_until(Until until) {
        Cpu& c = m_.cpu();
        const Cycles limit = c.now() + Cycles{a_.max_cycles};
        bool first = true;
        while (c.now() < limit) {
            if (!first && at_break()) {
                for (const auto& [id, a] : breaks_)
                    if (a == c.pc()) fmt::print("Breakpoint {}, ", id);
                break;
            }
            first = false;
            if (one() || until()) break;
            if (c.pending_stop() == StopReason::Halted || c.pending_stop() == StopReason::ResetLoop) {
                fmt::print("stopped: {}\n", to_string(c.pending_stop()));
                break;
            }
        }
        if (c.now() >= limit) fmt::print("cycle limit ({} cycles) reached, ", a_.max_cycles);
        show_pc();
    }
    void go(uint64_t) {
        run_until([] { return false; });
    }
    void stepi(unsigned long n) {
        for (unsigned long i = 0; i < n; ++i)
            if (one()) break;
        show_pc();
    }
    // A C line step: until the PC is at the start of another C line (of this function or
    // any: `over` keeps going through calls made from here, by stack depth).
    void step_line(bool over) {
        Cpu& c = m_.cpu();
        const auto here = syms_.line_at(c.pc());
        const uint8_t sp0 = c.sp();
        std::multiset<uint16_t> starts;
        for (const auto& l : syms_.c_lines()) starts.insert(l.addr);
        run_until([&] {
            if (!starts.count(c.pc())) return false;
            if (over && c.sp() > sp0) return false;  // inside a call made from this line
            // A function's entry carries its header line: stop after the prologue, as gdb
            // does, unless the body's first line starts at the entry too (no prologue).
            if (const Function* f = syms_.function_at(c.pc()); f && f->start == c.pc() && starts.count(c.pc()) < 2)
                return false;
            const auto l = syms_.line_at(c.pc());
            return !here || !l || l->line != here->line || l->file != here->file;
        });
    }
    void finish() {
        Cpu& c = m_.cpu();
        const uint8_t sp0 = c.sp();
        run_until([&] { return c.sp() < sp0 - 1; });
    }

    // Continues until UART0 has sent a whole SLIP frame (an NSP packet), and shows it.
    void until_packet() {
        PacketSpotter spot(m_.find<Uart0>());
        if (!m_.find<Uart0>()) throw std::runtime_error("this machine has no UART0");
        std::optional<std::vector<uint8_t>> pkt;
        run_until([&] { return (pkt = spot.poll()).has_value(); });
        if (pkt) fmt::print("UART0 sent a packet of {} bytes (SLIP-escaped, without FENDs): {}\n", pkt->size(), hex(*pkt));
    }

    void regs() {
        Cpu& c = m_.cpu();
        fmt::print("PC 0x{:04X}  A 0x{:02X}  B 0x{:02X}  PSW 0x{:02X}  SP 0x{:02X}  DPTR 0x{:02X}{:02X}  R0-R7", c.pc(), c.a(),
                   c.b(), c.psw(), c.sp(), c.read_direct(0x83), c.read_direct(0x82));
        for (unsigned i = 0; i < 8; ++i) fmt::print(" {:02X}", c.r(i));
        fmt::print("\ncycles {}  instructions {}\n", c.now().n, c.instructions());
    }
    void examine(const std::string& space, uint32_t addr, uint32_t n) {
        const Space s = space == "xram" || space == "xdata" ? Space::Xdata
                        : space == "code"                   ? Space::Code
                        : space == "sfr"                    ? Space::Sfr
                                                            : Space::Idata;
        const auto b = bytes(s, static_cast<uint16_t>(addr), static_cast<uint16_t>(n));
        for (uint32_t i = 0; i < n; i += 16) {
            fmt::print("{} 0x{:04X}:", space, addr + i);
            for (uint32_t k = i; k < n && k < i + 16; ++k) fmt::print(" {:02X}", b[k]);
            fmt::print("\n");
        }
    }
    void print_var(const std::string& name) {
        const Variable* v = syms_.find_variable(name);
        if (!v) {
            const Function* f = syms_.function_at(m_.cpu().pc());
            if (f) v = syms_.find_variable(f->name + "." + name);  // a local of the current function
        }
        if (!v) throw std::runtime_error(fmt::format("no variable '{}'", name));
        const uint16_t n = v->size ? v->size : 1;
        const auto b = bytes(v->space, v->addr, n);
        fmt::print("{} ({} 0x{:04X}, {} bytes) =", name, space_name(v->space), v->addr, n);
        if (n <= 4) {
            uint32_t x = 0;
            for (size_t i = 0; i < b.size(); ++i) x |= static_cast<uint32_t>(b[i]) << (8 * i);  // SDCC: little endian
            fmt::print(" {} (0x{:0{}X})\n", x, x, 2 * n);
        } else {
            fmt::print(" {{{}}}\n", hex(b));
        }
    }
    void where() {
        const auto chain = call_chain(m_.cpu(), syms_);
        for (size_t k = 0; k < chain.size(); ++k) fmt::print("#{} {}\n", k, location(chain[k]));
    }
    void help() {
        fmt::print("break LOC (0xADDR | function | file.c:LINE), delete N, continue, step, next, finish, stepi [N],\n"
                   "uart (continue until UART0 has sent a packet), regs, x iram|xram|code|sfr ADDR [N], print VAR,\n"
                   "watch VAR|xram:ADDR|iram:ADDR, where, quit\n");
    }

    const DebugArgs& a_;
    Machine m_;
    SymbolTable syms_;
    CodeSymbolizer names_;
    DebugBoard board_;
    std::map<int, uint16_t> breaks_;
    std::vector<Watch> watches_;
    int next_id_ = 0;
};

}  // namespace

int run_monitor(const DebugArgs& a) {
    if (a.image.empty()) throw InputError("debug: an IMAGE is needed (or --sdcdb-server)");
    Monitor mon(a);
    std::ifstream script;
    if (!a.script.empty()) {
        script.open(a.script);
        if (!script) throw InputError(fmt::format("{}: cannot open (--script)", a.script));
    }
    std::istream& in = a.script.empty() ? std::cin : script;
    const bool echo = !a.script.empty();
    for (std::string line;;) {
        if (!echo) fmt::print("(iss) "), std::fflush(stdout);
        if (!std::getline(in, line)) break;
        if (echo) fmt::print("(iss) {}\n", line);
        if (!mon.command(line)) break;
    }
    return exit_status::kRequestedStop;
}

}  // namespace iss
