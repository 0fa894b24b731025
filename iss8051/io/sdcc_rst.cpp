// SDCC's .rst (sdld -u) file (format: io/sdcc_parse.h).
#include "io/sdcc_parse.h"

namespace iss::sdcc {

// ---------------------------------------------------------------------------------------
// .rst

std::string asm_source_name(const fs::path& rst) {
    // sdas names the listing after its source; SDCC's own sources are .asm.
    for (const char* ext : {".asm", ".s", ".a51"}) {
        fs::path p = rst;
        p.replace_extension(ext);
        std::error_code ec;
        if (fs::exists(p, ec)) return p.filename().string();
    }
    return rst.stem().string() + ".asm";
}

namespace {

// What the expressions of parse_rst need at the start of a line: `^\s*\.` (directives),
// `^;` (comments), `^\s*C` (C$ line records), `^[A-Za-z_.]` (labels).
struct Lead {
    bool dot, semi, c, label;
};

Lead lead_of(std::string_view s) {
    const size_t nb = s.find_first_not_of(" \t\n\v\f\r");
    const char first = nb == std::string_view::npos ? '\0' : s[nb];
    const char s0 = s.empty() ? '\0' : s[0];
    const bool alpha = (s0 >= 'A' && s0 <= 'Z') || (s0 >= 'a' && s0 <= 'z');
    return {first == '.', s0 == ';', first == 'C', alpha || s0 == '_' || s0 == '.'};
}

}  // namespace

void parse_rst(const std::string& text, const std::string& file, Raw& raw) {
    static const std::regex label_re(R"(^([A-Za-z_.][A-Za-z0-9_.$]*)\s*(::?))");
    static const std::regex area_re(R"(^\s*\.area\s+([A-Za-z_.$][A-Za-z0-9_.$]*)\s*(?:\(([^)]*)\))?)", std::regex::icase);
    static const std::regex module_re(R"(^\s*\.module\s+(\S+))", std::regex::icase);
    static const std::regex ds_re(R"(^\s*\.(?:ds|blkb|rmb)\s+((?:0x)?[0-9A-Fa-f]+)\b)", std::regex::icase);
    static const std::regex func_re(R"(^;\s+function\s+(\S+))");
    static const std::regex cline_re(R"(^\s*(C\$\S+?)\s*==\s*\.)");
    static const std::regex ccomment_re(R"(^;\s+([^\s:;]+\.[A-Za-z]+):(\d+): )");  // ";	main.c:16: for (...)"
    const std::string src = asm_source_name(fs::path(file));
    std::string module = fs::path(file).stem().string();
    std::map<std::string, std::string> attrs;  // area -> attributes first given
    std::string area;
    Space space = Space::Unknown;
    std::string pending_function;  // from "; function NAME"
    // SDCC marks each C line with "C$file$line$level$block ==." (--debug) and a comment
    // ";\tfile:line: text" (always), both at the location of the next code. The map keeps
    // one address per C$ name, the last, so a line whose code is split (a for loop's init
    // and step) has its first part only here.
    std::vector<SourceLine> pending_c;
    constexpr size_t kNoLabel = SIZE_MAX;
    size_t last_label = kNoLabel;  // index into raw.syms (which grows)
    const size_t first_sym = raw.syms.size();
    const auto lines = split_lines(text, file);
    for (size_t i = 0; i < lines.size(); ++i) {
        const std::string& l = lines[i];
        const size_t ln = i + 1;
        if (l.size() < kRstSourceCol || l.compare(0, kRstLocCol, std::string(kRstLocCol, ' ')) != 0)
            continue;  // page headings, byte continuation lines
        const std::string_view loc_s = trim(std::string_view(l).substr(kRstLocCol, kRstLocLen));
        const std::string_view num_s = trim(std::string_view(l).substr(kRstLineCol, kRstLineLen));
        if (!num_s.empty() && !all_digits(num_s)) continue;  // not a listing line
        std::optional<uint32_t> loc;
        if (!loc_s.empty()) {
            loc = parse_uint(loc_s, 16);
            if (!loc || loc_s.size() != kRstLocLen) fail(file, ln, fmt::format("bad location '{}'", loc_s));
        }
        const std::string source = l.substr(kRstSourceCol);
        // std::regex is slow (it dominated start-up with symbols): each expression runs
        // only where the line's first characters allow it to match at all.
        const Lead lead = lead_of(source);
        std::smatch m;
        if (lead.dot && std::regex_search(source, m, module_re)) {
            module = m[1].str();
            raw.add_module(module);
        } else if (lead.dot && std::regex_search(source, m, area_re)) {
            area = m[1].str();
            if (m[2].matched) attrs.emplace(area, m[2].str());
            space = area_space(area, attrs.count(area) ? attrs[area] : std::string("REL"));
            last_label = kNoLabel;
        } else if (lead.semi && std::regex_search(source, m, func_re)) {
            pending_function = m[1].str();
        } else if (lead.c && std::regex_search(source, m, cline_re)) {
            if (auto d = parse_debug_name(m[1].str()); d && d->kind == DebugName::CLine)
                pending_c.push_back(SourceLine{d->file, d->line, 0, true});
        } else if (lead.semi && std::regex_search(source, m, ccomment_re)) {
            const auto cl = parse_uint(m[2].str(), 10);
            if (!cl) fail(file, ln, fmt::format("bad C line number '{}'", m[2].str()));
            pending_c.push_back(SourceLine{m[1].str(), *cl, 0, true});
        } else if (lead.label && std::regex_search(source, m, label_re) && loc) {
            const std::string name = m[1].str();
            Raw::Sym s;
            s.name = name;
            s.value = *loc;
            s.area = area;
            s.space = space;
            s.module = module;
            s.global = m[2].str() == "::";
            s.prio = kFromRst;
            s.function_hint = !pending_function.empty() && c_name(name) == pending_function;
            if (s.function_hint) pending_function.clear();
            raw.syms.push_back(std::move(s));
            last_label = raw.syms.size() - 1;
        } else if (lead.dot && std::regex_search(source, m, ds_re) && loc && last_label != kNoLabel &&
                   raw.syms[last_label].value == *loc && raw.syms[last_label].space != Space::Code) {
            if (auto n = parse_uint(m[1].str(), starts_with(m[1].str(), "0x") ? 16 : 10)) raw.syms[last_label].ds_size = *n;
            last_label = kNoLabel;
        }
        if (loc && !pending_c.empty()) {
            if (space == Space::Code)
                for (SourceLine& c : pending_c) {
                    c.addr = static_cast<uint16_t>(*loc);
                    raw.lines.push_back(c);
                }
            pending_c.clear();
        }
        // A line that assembled to code bytes: its address and line of the .asm.
        if (loc && space == Space::Code && !num_s.empty()) {
            const std::string_view bytes = trim(std::string_view(l).substr(kRstBytesCol, kRstBytesEnd - kRstBytesCol));
            const auto n = parse_uint(num_s, 10);
            if (!n) fail(file, ln, fmt::format("bad line number '{}'", num_s));
            if (!bytes.empty()) raw.lines.push_back(SourceLine{src, *n, static_cast<uint16_t>(*loc), false});
        }
    }
    // Labels declared global with .globl elsewhere in the module are global too.
    static const std::regex globl_re(R"(^\s*\.globl\s+(\S+))", std::regex::icase);
    std::set<std::string> globls;
    for (const std::string& l : lines)
        if (l.size() > kRstSourceCol && lead_of(std::string_view(l).substr(kRstSourceCol)).dot) {
            std::smatch m;
            const std::string source = l.substr(kRstSourceCol);
            if (std::regex_search(source, m, globl_re)) globls.insert(m[1].str());
        }
    for (size_t k = first_sym; k < raw.syms.size(); ++k)
        if (globls.count(raw.syms[k].name)) raw.syms[k].global = true;
}

}  // namespace iss::sdcc
