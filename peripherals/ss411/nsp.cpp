// NSP framing, CRC and packet layouts (shared/reference/nsp.md).
//
// Decisions where nsp.md leaves room:
//  - The decoder's cap applies to the unescaped packet (DEST through CRC_H), default 300
//    bytes; a longer frame is rejected as oversized when its closing FEND arrives.
//  - FESC FEND is a bad escape, and the FEND still ends the frame (RFC 1055 leaves it
//    undefined; resynchronising on every FEND is what a receiver can always do).
//  - A reply's data that does not fit its layout is printed anyway: missing bytes give
//    "truncated", extra bytes "extra"; the packet is not rejected for it.
#include "ss411/nsp.h"

#include <algorithm>
#include <cctype>
#include <cstring>

#include <fmt/format.h>

namespace iss::nsp {
namespace {

constexpr uint16_t kCrcPoly = 0x8408;  // 0x1021 reflected

constexpr std::array<uint16_t, 256> make_crc_table() {
    std::array<uint16_t, 256> t{};
    for (unsigned i = 0; i < 256; ++i) {
        uint16_t c = static_cast<uint16_t>(i);
        for (int k = 0; k < 8; ++k) c = static_cast<uint16_t>((c >> 1) ^ ((c & 1) ? kCrcPoly : 0));
        t[i] = c;
    }
    return t;
}
constexpr auto kCrcTable = make_crc_table();

bool iequal(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
               return std::toupper(static_cast<unsigned char>(x)) == std::toupper(static_cast<unsigned char>(y));
           });
}

uint32_t read_le(std::span<const uint8_t> d, size_t at, size_t n) {
    uint32_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= static_cast<uint32_t>(d[at + i]) << (8 * i);
    return v;
}

nlohmann::json scaled(int64_t raw, const Field& f) {
    if (f.scale == 1.0) return raw;
    return static_cast<double>(raw) * f.scale;
}

}  // namespace

uint16_t crc16(std::span<const uint8_t> bytes, uint16_t crc) {
    for (uint8_t b : bytes) crc = static_cast<uint16_t>((crc >> 8) ^ kCrcTable[(crc ^ b) & 0xFF]);
    return crc;
}

std::vector<uint8_t> packet_bytes(const Packet& p) {
    std::vector<uint8_t> out;
    out.reserve(3 + p.data.size() + kCrcBytes);
    out.push_back(p.dest);
    out.push_back(p.src);
    out.push_back(p.mcf);
    out.insert(out.end(), p.data.begin(), p.data.end());
    const uint16_t crc = crc16(out);
    out.push_back(static_cast<uint8_t>(crc & 0xFF));
    out.push_back(static_cast<uint8_t>(crc >> 8));
    return out;
}

std::vector<uint8_t> slip_encode(std::span<const uint8_t> body) {
    std::vector<uint8_t> out;
    out.reserve(body.size() + 4);
    out.push_back(kFend);
    for (uint8_t b : body) {
        if (b == kFend) {
            out.push_back(kFesc);
            out.push_back(kTfend);
        } else if (b == kFesc) {
            out.push_back(kFesc);
            out.push_back(kTfesc);
        } else {
            out.push_back(b);
        }
    }
    out.push_back(kFend);
    return out;
}

std::optional<Packet> parse_packet(std::span<const uint8_t> bytes) {
    if (bytes.size() < kMinPacket || crc16(bytes) != 0) return std::nullopt;
    Packet p;
    p.dest = bytes[0];
    p.src = bytes[1];
    p.mcf = bytes[2];
    p.data.assign(bytes.begin() + 3, bytes.end() - kCrcBytes);
    return p;
}

const char* reject_name(Reject r) {
    switch (r) {
    case Reject::BadEscape: return "bad_escape";
    case Reject::TooShort: return "too_short";
    case Reject::Oversized: return "oversized";
    case Reject::BadCrc: return "bad_crc";
    }
    return "?";
}

// ---------------------------------------------------------------------------------------
// Streaming decoder

void StreamDecoder::start_frame() {
    buf_.clear();
    escape_ = false;
    fault_.reset();
    wire_ = 1;  // the FEND that opens it
}

void StreamDecoder::resync() {
    synced_ = false;
    start_frame();
    wire_ = 0;
}

std::optional<Frame> StreamDecoder::push(uint8_t byte) {
    if (!synced_) {
        if (byte != kFend) {
            ++unsynced_;
            return std::nullopt;
        }
        synced_ = true;
        start_frame();
        return std::nullopt;
    }
    ++wire_;
    if (byte == kFend) {
        if (escape_ && !fault_) fault_ = Reject::BadEscape;
        if (buf_.empty() && !fault_) {
            ++empty_;
            start_frame();
            return std::nullopt;
        }
        Frame f;
        f.error = fault_;
        f.wire_bytes = wire_;
        if (!f.error && buf_.size() < kMinPacket) f.error = Reject::TooShort;
        if (!f.error) {
            if (auto p = parse_packet(buf_)) f.packet = std::move(*p);
            else f.error = Reject::BadCrc;
        }
        f.bytes = std::move(buf_);
        if (f.error) ++rejected_[static_cast<size_t>(*f.error)];
        else ++accepted_;
        start_frame();
        return f;
    }
    if (fault_) return std::nullopt;  // the frame is lost: wait for its FEND
    uint8_t c = byte;
    if (escape_) {
        escape_ = false;
        if (byte == kTfend) c = kFend;
        else if (byte == kTfesc) c = kFesc;
        else {
            fault_ = Reject::BadEscape;
            return std::nullopt;
        }
    } else if (byte == kFesc) {
        escape_ = true;
        return std::nullopt;
    }
    if (buf_.size() >= max_packet_) {
        fault_ = Reject::Oversized;
        return std::nullopt;
    }
    buf_.push_back(c);
    return std::nullopt;
}

uint64_t StreamDecoder::rejected_total() const {
    uint64_t n = 0;
    for (uint64_t r : rejected_) n += r;
    return n;
}

nlohmann::json StreamDecoder::counters() const {
    nlohmann::json rej = nlohmann::json::object();
    for (size_t i = 0; i < kRejectReasons; ++i) rej[reject_name(static_cast<Reject>(i))] = rejected_[i];
    return {{"accepted", accepted_},
            {"rejected", rej},
            {"empty_frames", empty_},
            {"unsynced_bytes", unsynced_},
            {"max_packet", max_packet_}};
}

// ---------------------------------------------------------------------------------------
// Field decoding

size_t field_size(FieldType t) {
    switch (t) {
    case FieldType::U8:
    case FieldType::I8: return 1;
    case FieldType::U16:
    case FieldType::I16: return 2;
    case FieldType::U32:
    case FieldType::I32:
    case FieldType::F32: return 4;
    case FieldType::Ascii:
    case FieldType::Hex: return 0;
    }
    return 0;
}

std::string hex(std::span<const uint8_t> bytes) {
    std::string s;
    s.reserve(bytes.size() * 3);
    for (size_t i = 0; i < bytes.size(); ++i) {
        if (i) s += ' ';
        s += fmt::format("{:02X}", bytes[i]);
    }
    return s;
}

nlohmann::json decode_fields(std::span<const uint8_t> data, const std::vector<Field>& fields) {
    nlohmann::json out = nlohmann::json::object();
    size_t at = 0;
    for (size_t k = 0; k < fields.size(); ++k) {
        const Field& f = fields[k];
        const size_t left = data.size() - at;
        const size_t n = field_size(f.type);
        if (n == 0) {
            // A variable field takes what the fixed fields after it leave.
            size_t after = 0;
            for (size_t j = k + 1; j < fields.size(); ++j) after += field_size(fields[j].type);
            const size_t take = left > after ? left - after : 0;
            const auto bytes = data.subspan(at, take);
            if (f.type == FieldType::Ascii) {
                std::string s;
                for (uint8_t b : bytes) s += (b >= 0x20 && b < 0x7F) ? static_cast<char>(b) : '?';
                out[f.name] = s;
            } else {
                out[f.name] = hex(bytes);
            }
            at += take;
            continue;
        }
        if (left < n) {
            out["truncated"] = true;
            break;
        }
        const uint32_t raw = read_le(data, at, n);
        switch (f.type) {
        case FieldType::U8:
        case FieldType::U16:
        case FieldType::U32: out[f.name] = scaled(raw, f); break;
        case FieldType::I8: out[f.name] = scaled(static_cast<int8_t>(raw), f); break;
        case FieldType::I16: out[f.name] = scaled(static_cast<int16_t>(raw), f); break;
        case FieldType::I32: out[f.name] = scaled(static_cast<int32_t>(raw), f); break;
        case FieldType::F32: {
            float v;
            std::memcpy(&v, &raw, sizeof v);  // the host is little-endian like the wire
            out[f.name] = static_cast<double>(v);
            break;
        }
        default: break;
        }
        at += n;
    }
    if (at < data.size() && !out.contains("truncated")) out["extra"] = hex(data.subspan(at));
    return out;
}

// ---------------------------------------------------------------------------------------
// Command table

const CommandInfo* CommandTable::find(uint8_t c) const {
    for (const auto& i : commands)
        if (i.code == c) return &i;
    return nullptr;
}

const CommandInfo* CommandTable::find(std::string_view name) const {
    for (const auto& i : commands)
        if (iequal(i.name, name)) return &i;
    return nullptr;
}

const AppItem* CommandTable::find_app(uint8_t c, uint8_t id) const {
    const auto& items = c == code::kAppTelemetry ? app_telemetry : app_command;
    if (c != code::kAppTelemetry && c != code::kAppCommand) return nullptr;
    for (const auto& i : items)
        if (i.id == id) return &i;
    return nullptr;
}

std::string CommandTable::name_of(uint8_t c) const {
    if (const auto* i = find(c)) return i->name;
    return fmt::format("0x{:02X}", c);
}

std::vector<Field> CommandTable::request_layout(uint8_t c, std::optional<uint8_t> app_id) const {
    const auto* info = find(c);
    if (!info) return {};
    std::vector<Field> layout = info->request;
    if (c == code::kAppCommand && app_id)
        if (const auto* item = find_app(c, *app_id)) layout.insert(layout.end(), item->fields.begin(), item->fields.end());
    return layout;
}

nlohmann::json CommandTable::decode(const Packet& p, bool reply) const {
    const auto* info = find(p.code());
    const auto raw = [&] {
        nlohmann::json j = nlohmann::json::object();
        if (!p.data.empty()) j["data"] = hex(p.data);
        return j;
    };
    if (!info || (reply && !p.ack())) return raw();
    const bool app = p.code() == code::kAppTelemetry || p.code() == code::kAppCommand;
    // APP_TELEMETRY replies and APP_COMMAND requests carry the item's values after the ID.
    const bool item_values = app && (reply == (p.code() == code::kAppTelemetry));
    std::vector<Field> layout = reply ? info->reply : info->request;
    if (item_values && !p.data.empty()) {
        const auto* item = find_app(p.code(), p.data[0]);
        if (!item) {
            nlohmann::json j = decode_fields(std::span<const uint8_t>(p.data).first(1), {{"id", FieldType::U8}});
            if (p.data.size() > 1) j["values"] = hex(std::span<const uint8_t>(p.data).subspan(1));
            return j;
        }
        layout.insert(layout.end(), item->fields.begin(), item->fields.end());
        nlohmann::json j = decode_fields(p.data, layout);
        j["item"] = item->name;
        return j;
    }
    if (layout.empty()) return raw();
    return decode_fields(p.data, layout);
}

const CommandTable& ss411_commands() {
    using T = FieldType;
    // The sensor constants of docs/ICD.md, read (APP_TELEMETRY 3) and written (APP_COMMAND 6).
    static const std::vector<Field> sensor{{"h", T::F32},     {"rho_x", T::F32},   {"rho_y", T::F32},
                                           {"psi", T::F32},   {"phi", T::F32},     {"n_glass", T::F32},
                                           {"pitch", T::F32}, {"d_x", T::F32},     {"d_y", T::F32},
                                           {"seam_px", T::F32}};
    // The unit's peak model (eq. 18, ss_peak_t), read (APP_TELEMETRY 4) and written
    // (APP_COMMAND 9): the NLSQ's K, E, F, U_MAX^2 with c1, c2, c4, c5, U_MAX, in the
    // firmware's order (docs/ICD.md).
    static const std::vector<Field> peak_model{{"e", T::F32},     {"c4", T::F32},   {"c5", T::F32},
                                               {"f", T::F32},     {"k", T::F32},    {"umax2", T::F32},
                                               {"umax", T::F32},  {"c1", T::F32},   {"c2", T::F32}};
    static const CommandTable table{
        .commands =
            {
                {code::kPing, "PING", {}, {{"id", T::Ascii}}, "identification string"},
                {code::kInit, "INIT", {{"addr", T::U32}}, {}, "start the application at addr (bootloader)"},
                {code::kPeek, "PEEK", {{"addr", T::U16}, {"length", T::U8}}, {{"data", T::Hex}}, "read memory"},
                {code::kPoke, "POKE", {{"addr", T::U16}, {"data", T::Hex}}, {}, "write memory"},
                {code::kTelemetry,
                 "TELEMETRY",
                 {},
                 {{"frame", T::U16},
                  {"rx_frames", T::U16},
                  {"rx_errors", T::U16},
                  {"bad_crc", T::U16},
                  {"too_short", T::U16},
                  {"not_for_us", T::U16},
                  {"nacks", T::U16},
                  {"exposure_us", T::U16, 1.0, "us"},
                  {"temperature_c", T::I16, 0.1, "degC"}},
                 "standard telemetry (docs/ICD.md)"},
                {code::kCrc, "CRC", {}, {{"crc", T::U16}}, "CRC of the application area 0x0000-0x73FF"},
                {code::kAppTelemetry, "APP_TELEMETRY", {{"id", T::U8}}, {{"id", T::U8}}, "read an application item"},
                {code::kAppCommand, "APP_COMMAND", {{"id", T::U8}}, {}, "write an application item"},
                {code::kSunVector,
                 "SUN_VECTOR",
                 {},
                 {{"x", T::F32},
                  {"y", T::F32},
                  {"z", T::F32},
                  {"status", T::U8},
                  {"fault", T::U8},
                  {"image_type", T::U8},
                  {"iterations", T::U8},
                  {"residual", T::F32},
                  {"exposure_us", T::U16, 1.0, "us"},
                  {"temperature_c", T::I16, 0.1, "degC"},
                  {"frame", T::U16},
                  {"m_x", T::F32},
                  {"m_y", T::F32}},
                 "latest sun vector"},
                {code::kSync, "SYNC", {}, {}, "start a measurement now"},
                {code::kPatch,
                 "PATCH",
                 {{"addr", T::U16}, {"data", T::Hex}, {"crc", T::U16}},
                 {{"crc", T::U16}},
                 "write flash at addr (0x7400-0x79FF); crc = CRC-16/MCRF4XX of data"},
            },
        .app_telemetry =
            {
                {0x01,
                 "CONFIG",
                 {{"exposure_us", T::U16, 1.0, "us"},
                  {"mode", T::U8},
                  {"peak_pct", T::U8},
                  {"dip_pct", T::U8},
                  {"max_iter", T::U8},
                  {"tol_px", T::F32},
                  {"exposure_max_us", T::U16, 1.0, "us"},
                  {"from_flash", T::U8}}},
                {0x02,
                 "HEALTH",
                 {{"temperature_c", T::I16, 0.1, "degC"},
                  {"rx_errors", T::U16},
                  {"bad_crc", T::U16},
                  {"too_short", T::U16},
                  {"reset_source", T::U16}}},
                {0x03,
                 "SENSOR",
                 sensor},
                {0x04, "PEAK_MODEL", peak_model},
            },
        .app_command =
            {
                {0x01, "EXPOSURE", {{"exposure_us", T::U16, 1.0, "us"}}},
                {0x02, "MODE", {{"mode", T::U8}}},
                {0x03, "THRESHOLD", {{"peak_pct", T::U8}, {"dip_pct", T::U8}}},
                {0x04, "SAVE_CONFIG", {}},
                {0x05, "SOLVER", {{"max_iter", T::U8}, {"tol_px", T::F32}}},
                {0x06,
                 "SENSOR",
                 sensor},
                {0x07, "DEFAULTS", {}},
                {0x08,
                 "EXPOSURE_LIMITS",
                 {{"exposure_max_us", T::U16, 1.0, "us"}, {"target_counts", T::U16}, {"min_counts", T::U16}}},
                {0x09, "PEAK_MODEL", peak_model},
                {0x0A, "SUN_LINE", {{"sun_q8", T::U16}}},
            },
    };
    return table;
}

}  // namespace iss::nsp
