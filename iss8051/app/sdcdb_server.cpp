// `iss8051 debug --sdcdb-server`: the simulator side of sdcdb, SDCC's source-level
// debugger (docs/DEBUGGING.md). sdcdb connects to 127.0.0.1:9756 and drives the simulator
// with ucsim commands; this answers the ones it sends, plus `where` and `uart` (sdcdb's
// `! CMD` passes a command to the simulator).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "app/debug_session.h"
#include "app/exit_status.h"
#include "f41x/uart0.h"
#include "io/input_error.h"

namespace iss {
namespace {

// The simulator side of sdcdb (SDCC's source-level debugger): sdcdb connects to
// 127.0.0.1:9756 and drives the simulator with ucsim commands (/work/notes/
// ucsim_protocol.md §1). Every command gets one reply ending in a NUL, written at once:
// no echo, "\n" line ends, the formats sdcdb parses (docs/DEBUGGING.md).
class SdcdbServer {
public:
    explicit SdcdbServer(const DebugArgs& a) : a_(a) {}

    int serve() {
        const int ls = ::socket(AF_INET, SOCK_STREAM, 0);
        if (ls < 0) throw std::runtime_error("socket");
        int one = 1;
        ::setsockopt(ls, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        sockaddr_in addr{};
        addr.sin_family = AF_INET;
        addr.sin_port = htons(static_cast<uint16_t>(a_.port));
        addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (::bind(ls, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0 || ::listen(ls, 1) < 0)
            throw InputError(fmt::format("--sdcdb-server: cannot listen on 127.0.0.1:{}: {}", a_.port, std::strerror(errno)));
        fmt::print(stderr, "iss8051: sdcdb server on 127.0.0.1:{}\n", a_.port);
        const int fd = ::accept(ls, nullptr, nullptr);
        ::close(ls);
        if (fd < 0) throw std::runtime_error("accept");
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        send(fd, "iss8051 " ISS8051_VERSION " (ucsim commands for sdcdb)\n");
        std::string buf;
        char chunk[4096];
        for (;;) {
            const ssize_t n = ::read(fd, chunk, sizeof chunk);
            if (n <= 0) break;
            buf.append(chunk, static_cast<size_t>(n));
            for (size_t nl; (nl = buf.find('\n')) != std::string::npos;) {
                std::string line = buf.substr(0, nl);
                buf.erase(0, nl + 1);
                if (!line.empty() && line.back() == '\r') line.pop_back();
                const bool log = std::getenv("ISS8051_SDCDB_LOG") != nullptr;
                if (log) fmt::print(stderr, ">> {}\n", line);
                if (line == "quit") {
                    ::close(fd);
                    return exit_status::kRequestedStop;
                }
                std::string r = reply(line);
                if (log) fmt::print(stderr, "<< {}\n", r);
                send(fd, std::move(r));
            }
        }
        ::close(fd);
        return exit_status::kRequestedStop;
    }

private:
    static void send(int fd, std::string s) {
        s.push_back('\0');
        for (size_t off = 0; off < s.size();) {
            const ssize_t n = ::write(fd, s.data() + off, s.size() - off);
            if (n <= 0) return;
            off += static_cast<size_t>(n);
        }
    }
    static uint32_t num(const std::string& s) { return static_cast<uint32_t>(std::stoul(s, nullptr, 0)); }

    void load() {
        board_ = {};
        m_ = std::make_unique<Machine>(DeviceKind::C8051F411);
        load_debug_image(*m_, image_);
        syms_ = SymbolTable::load(image_);  // for `where`, and the board's stage names
        board_ = attach_board(*m_, a_, syms_, image_);
    }

    uint8_t peek(Space s, uint16_t a) {
        Cpu& c = m_->cpu();
        switch (s) {
        case Space::Xdata: return a < c.xram().size() ? c.xram()[a] : 0;
        case Space::Code: return a < c.code().size() ? c.code()[a] : 0xFF;
        case Space::Sfr: return a == 0x99 ? 0 : c.read_direct(static_cast<uint8_t>(a | 0x80));  // SBUF0 reads pop RX
        default: return c.iram()[a & 0xFF];
        }
    }
    static Space space_of(const std::string& w) {
        if (w == "xram") return Space::Xdata;
        if (w == "rom") return Space::Code;
        if (w == "sfr") return Space::Sfr;
        return Space::Idata;
    }

    // Runs one instruction at a time until a breakpoint (after the first instruction), the
    // cycle limit or a halt. Each step is settled (Cpu::settle): a breakpoint is where the
    // next instruction that runs is, so an interrupt due there is taken first and the
    // breakpoint is hit once, after its RETI (sdcdb counts calls by its entry and exit
    // breakpoints: one exit seen twice unbalances its call stack, and it reports main's exit).
    void go() {
        Cpu& c = m_->cpu();
        const Cycles limit = c.now() + Cycles{a_.max_cycles};
        do {
            c.step();
            c.settle();
        } while (!breaks_.count(c.pc()) && c.now() < limit && c.pending_stop() != StopReason::Halted &&
                 c.pending_stop() != StopReason::ResetLoop);
    }
    void next() {
        Cpu& c = m_->cpu();
        const uint8_t op = c.code()[c.pc()];
        const bool call = op == 0x12 || (op & 0x1F) == 0x11;
        const uint16_t after = static_cast<uint16_t>(c.pc() + (op == 0x12 ? 3 : 2));
        c.step();
        c.settle();
        if (!call) return;
        const Cycles limit = c.now() + Cycles{a_.max_cycles};
        while (c.pc() != after && !breaks_.count(c.pc()) && c.now() < limit) {
            c.step();
            c.settle();
        }
    }

    std::string dump_lines(Space s, uint32_t from, uint32_t to, int width) {
        std::string out;
        for (uint32_t a = from; a <= to; a += 8) {
            out += fmt::format("0x{:0{}x}", a, width);
            std::string ascii;
            for (uint32_t k = 0; k < 8; ++k) {
                const uint8_t v = peek(s, static_cast<uint16_t>(a + k));
                out += fmt::format(" {:02x}", v);
                ascii += v >= 0x20 && v < 0x7F ? static_cast<char>(v) : '.';
            }
            out += " " + ascii + "\n";
        }
        return out;
    }

    std::string reply(const std::string& line) {
        std::istringstream in(line);
        std::string cmd;
        in >> cmd;
        std::vector<std::string> w;
        for (std::string x; in >> x;) w.push_back(x);
        try {
            if (cmd == "file") {
                image_ = line.substr(line.find(' ') + 1);
                if (!image_.empty() && image_.front() == '"') image_ = image_.substr(1, image_.rfind('"') - 1);
                load();
                return "";
            }
            if (!m_) return "Error: no program loaded (file \"IMAGE\")\n";
            Cpu& c = m_->cpu();
            if (cmd == "break") breaks_.insert(static_cast<uint16_t>(num(w.at(0))));
            else if (cmd == "clear") breaks_.erase(static_cast<uint16_t>(num(w.at(0))));
            else if (cmd == "reset" || cmd == "res") load();
            else if (cmd == "run" || cmd == "go") {
                if (!w.empty()) c.set_pc(static_cast<uint16_t>(num(w[0])));
                go();
            } else if (cmd == "step") {
                c.step();
                c.settle();
            }
            else if (cmd == "next") next();
            else if (cmd == "stop") return "";
            else if (cmd == "where" || cmd == "bt") {  // sdcdb: `! where` (sdcdb's own `where` cannot walk its stack)
                const auto chain = call_chain(c, syms_);
                std::string out;
                for (size_t k = 0; k < chain.size(); ++k) out += fmt::format("#{} {}\n", k, code_location(syms_, chain[k]));
                return out;
            } else if (cmd == "uart") {  // sdcdb: `! uart`
                PacketSpotter spot(m_->find<Uart0>());
                const Cycles limit = c.now() + Cycles{a_.max_cycles};
                std::optional<std::vector<uint8_t>> pkt;
                // Through breakpoints: sdcdb keeps one at every function's entry and exit,
                // and cannot say which are the user's.
                do c.step();
                while (!(pkt = spot.poll()) && c.now() < limit && c.pending_stop() != StopReason::Halted);
                if (!pkt) return fmt::format("no packet; stopped at 0x{:04x}\n", c.pc());
                std::string out = fmt::format("UART0 packet, {} bytes:", pkt->size());
                for (auto b : *pkt) out += fmt::format(" {:02x}", b);
                return out + fmt::format("; PC 0x{:04x}\n", c.pc());
            }
            else if (cmd == "pc") {
                if (!w.empty()) c.set_pc(static_cast<uint16_t>(std::stoul(w[0], nullptr, 10)));  // sdcdb: decimal
                else return fmt::format("PC 0x{:04x}\n", c.pc());  // sdcdb reads strtol(reply + 3)
            } else if (cmd == "di") return dump_lines(Space::Idata, num(w.at(0)), num(w.at(1)), 2);
            else if (cmd == "ds") return dump_lines(Space::Sfr, num(w.at(0)), num(w.at(1)), 2);
            else if (cmd == "dx") return dump_lines(Space::Xdata, num(w.at(0)), num(w.at(1)), 4);
            else if (cmd == "dump" && w.size() == 1) {  // a bit: the last character before \n
                const uint32_t bit = num(w[0]);
                const uint8_t byte = bit < 0x80 ? peek(Space::Idata, static_cast<uint16_t>(0x20 + bit / 8))
                                                : peek(Space::Sfr, static_cast<uint16_t>(bit & 0xF8));
                return fmt::format("0x{:02x} {}\n", bit, (byte >> (bit & 7)) & 1);
            } else if (cmd == "dump") {  // one line: the address, then every byte asked for
                const Space s = space_of(w.at(0));
                const uint32_t from = num(w.at(1)), to = num(w.at(2));
                std::string out = fmt::format("0x{:04x}", from);
                for (uint32_t a = from; a <= to; ++a) out += fmt::format(" {:02x}", peek(s, static_cast<uint16_t>(a)));
                return out + "\n";
            } else if (cmd == "set" && w.size() >= 3 && w[0] == "mem") {
                const Space s = space_of(w[1]);
                uint32_t a = num(w[2]);
                for (size_t i = 3; i < w.size(); ++i, ++a) {
                    const auto v = static_cast<uint8_t>(num(w[i]));
                    if (s == Space::Xdata) c.xram()[a & (c.xram().size() - 1)] = v;
                    else if (s == Space::Sfr) c.write_direct(static_cast<uint8_t>(a | 0x80), v);
                    else if (s == Space::Idata) c.iram()[a & 0xFF] = v;
                }
            } else if (cmd == "set" && w.size() == 3 && w[0] == "bit") {
                const uint32_t bit = num(w[1]);
                const uint8_t addr = static_cast<uint8_t>(bit < 0x80 ? 0x20 + bit / 8 : bit & 0xF8);
                const uint8_t old = bit < 0x80 ? c.iram()[addr] : c.read_direct(addr);
                const uint8_t nv = num(w[2]) ? (old | (1u << (bit & 7))) : (old & ~(1u << (bit & 7)));
                if (bit < 0x80) c.iram()[addr] = static_cast<uint8_t>(nv);
                else c.write_direct(addr, static_cast<uint8_t>(nv));
            }
            return "";
        } catch (const std::exception& e) {
            return fmt::format("Error: {}: {}\n", line, e.what());
        }
    }

    const DebugArgs& a_;
    std::string image_;
    std::unique_ptr<Machine> m_;
    SymbolTable syms_;
    DebugBoard board_;
    std::set<uint16_t> breaks_;
};

}  // namespace

int run_sdcdb_server(const DebugArgs& a) { return SdcdbServer(a).serve(); }

}  // namespace iss
