// What the two debuggers of `iss8051 debug` share (docs/DEBUGGING.md): the options, the
// machine with the SS-411 board attached when asked, a spotter for whole UART packets,
// and the call chain read from the stack.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "audit/stages.h"
#include "f41x/machine.h"
#include "io/symbols.h"
#include "ss411/bench_session.h"

namespace iss {

class Uart0;

struct DebugArgs {
    std::string image;
    std::string script;
    std::vector<double> sun;
    std::string frames;
    double frame_period = 0.2;
    bool board = false;
    uint64_t max_cycles = 2'000'000'000ULL;  // per continue
    bool sdcdb_server = false;
    int port = 9756;
};

// The SS-411 board on a debugged machine, when the options ask for one (--board, --sun,
// --frames): the board session and the stage-marker tap that feeds it.
struct DebugBoard {
    std::unique_ptr<Ss411Session> session;
    std::unique_ptr<MarkerTap> tap;
};
DebugBoard attach_board(Machine& m, const DebugArgs& a, const SymbolTable& syms, const std::string& image);

// Loads IMAGE into the machine's code memory (the flash block told, simif echo off).
void load_debug_image(Machine& m, const std::string& image);

// Follows UART0's transmitted bytes for a complete SLIP frame (NSP, ss411/nsp.h): FEND,
// at least one byte, FEND. Returns the frame once one has been sent since construction.
class PacketSpotter {
public:
    explicit PacketSpotter(const Uart0* u);
    std::optional<std::vector<uint8_t>> poll();

private:
    const Uart0* u_;
    size_t seen_;
    bool open_ = false;
    std::vector<uint8_t> cur_;
};

// "0xADDR <function+off> file.c:LINE", as much of it as the symbols give.
std::string code_location(const SymbolTable& syms, uint16_t pc);

// The call chain: the PC, then for each return address on the stack that follows an
// LCALL/ACALL into known code, the address of that call (as gdb shows a caller). A
// heuristic: a data byte pair that looks like a return address is shown too, and in an
// interrupt handler the interrupted address shows as a caller.
std::vector<uint16_t> call_chain(const Cpu& c, const SymbolTable& syms, int max_frames = 16);

// The monitor on stdin or --script (debug_monitor.cpp) and the sdcdb server
// (sdcdb_server.cpp); each returns the exit status.
int run_monitor(const DebugArgs& a);
int run_sdcdb_server(const DebugArgs& a);

}  // namespace iss
