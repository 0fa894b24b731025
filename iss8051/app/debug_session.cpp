#include "app/debug_session.h"

#include <utility>

#include <fmt/format.h>

#include "f41x/flash.h"
#include "f41x/uart0.h"
#include "io/image_loader.h"
#include "ss411/stage_ids.h"

namespace iss {

DebugBoard attach_board(Machine& m, const DebugArgs& a, const SymbolTable& syms, const std::string& image) {
    DebugBoard b;
    if (!a.board && a.sun.empty() && a.frames.empty()) return b;
    Ss411Options o;
    o.quiet = true;
    o.frames_path = a.frames;
    o.frame_period_s = a.frame_period;
    if (!a.sun.empty()) o.sun_theta_deg = a.sun[0], o.sun_azimuth_deg = a.sun.size() > 1 ? a.sun[1] : 0.0;
    b.session = std::make_unique<Ss411Session>(m, o, syms, image);
    b.tap = std::make_unique<MarkerTap>(m.cpu(), kSs411StageMarker);
    Ss411Session* s = b.session.get();
    b.tap->set_listener([s](uint8_t v, Cycles at) { s->on_stage_marker(v, at); });
    return b;
}

void load_debug_image(Machine& m, const std::string& image) {
    const Image img = load_image(image, m.device().code_size);
    m.cpu().load_code(img.bytes);
    if (auto* f = m.find<Flash>()) f->image_loaded();
    m.cpu().set_simif_echo(false);
}

PacketSpotter::PacketSpotter(const Uart0* u) : u_(u), seen_(u ? u->transmitted().size() : 0) {}

std::optional<std::vector<uint8_t>> PacketSpotter::poll() {
    if (!u_) return std::nullopt;
    const auto& tx = u_->transmitted();
    for (; seen_ < tx.size(); ++seen_) {
        const auto b = static_cast<uint8_t>(tx[seen_].frame & 0xFF);
        if (b == 0xC0) {
            if (!cur_.empty()) return std::exchange(cur_, {});
            open_ = true;
        } else if (open_) {
            cur_.push_back(b);
        }
    }
    return std::nullopt;
}

std::string code_location(const SymbolTable& syms, uint16_t pc) {
    std::string s = fmt::format("0x{:04X}", pc);
    if (const auto n = syms.code_name(pc); !n.empty()) s += " <" + n + ">";
    if (const auto l = syms.line_at(pc)) s += fmt::format(" {}:{}", l->file, l->line);
    return s;
}

std::vector<uint16_t> call_chain(const Cpu& c, const SymbolTable& syms, int max_frames) {
    std::vector<uint16_t> chain{c.pc()};
    const auto code = c.code();
    for (int sp = c.sp(); sp >= 0x08 && static_cast<int>(chain.size()) < max_frames; --sp) {
        const uint16_t ret = static_cast<uint16_t>(c.iram()[sp] << 8 | c.iram()[sp - 1]);
        const bool lcall = ret >= 3 && ret < code.size() && code[ret - 3] == 0x12;
        const bool acall = ret >= 2 && ret < code.size() && (code[ret - 2] & 0x1F) == 0x11;
        if ((lcall || acall) && syms.function_at(ret)) {
            chain.push_back(static_cast<uint16_t>(ret - (lcall ? 3 : 2)));
            --sp;  // both bytes of this return address
        }
    }
    return chain;
}

}  // namespace iss
