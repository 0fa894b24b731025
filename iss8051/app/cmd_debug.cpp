// `iss8051 debug`: the command line of the two debuggers (docs/DEBUGGING.md): the
// interactive monitor (debug_monitor.cpp) and the simulator sdcdb drives
// (sdcdb_server.cpp).
#include <memory>

#include <CLI/CLI.hpp>

#include "app/commands.h"
#include "app/debug_session.h"
#include "io/input_error.h"

namespace iss {
namespace {

int run_debug(const DebugArgs& a) {
    if (a.sdcdb_server) return run_sdcdb_server(a);
    if (a.image.empty()) throw InputError("debug: an IMAGE is needed (or --sdcdb-server)");
    return run_monitor(a);
}

}  // namespace

void add_debug_command(CLI::App& app, int& exit_code) {
    auto a = std::make_shared<DebugArgs>();
    auto* d = app.add_subcommand("debug", "an interactive monitor: breakpoints on C lines, steps, registers, memory, watches");
    d->add_option("image", a->image, "Intel HEX image, SDCC's symbol files next to it (not with --sdcdb-server)");
    d->add_flag("--sdcdb-server", a->sdcdb_server, "be the simulator sdcdb drives: listen on 127.0.0.1:9756 for one session");
    d->add_option("--port", a->port, "the --sdcdb-server port (default 9756, the one sdcdb connects to)");
    d->add_option("--script", a->script, "read the commands from FILE (echoed), not stdin");
    d->add_option("--sun", a->sun, "attach the board with the sun at THETA[,AZIMUTH]")->delimiter(',')->expected(1, 2);
    d->add_option("--frames", a->frames, "attach the board playing this frame file");
    d->add_option("--frame-period", a->frame_period, "seconds per frame (default 0.2)");
    d->add_flag("--board", a->board, "attach the SS-411 board");
    d->add_option("--max-cycles", a->max_cycles, "cycles one continue may run (default 2G)");
    d->callback([a, &exit_code] { exit_code = guarded([&] { return run_debug(*a); }); });
}

}  // namespace iss
