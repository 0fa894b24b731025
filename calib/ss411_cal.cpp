// ss411_cal: calibration and validation of an SS-411 on the (simulated) test rig, the
// paper's "Laboratory testing" (eq. 23, Table 4): docs/CALIBRATION.md.
//   sequence   joint angles spread over the field (uniform in solid angle)
//   collect    the firmware on the simulated board over a frame file: on-line estimates
//   fit        the twelve parameters from measurements (Eigen LevenbergMarquardt)
//   upload     the fitted sensor constants over NSP (APP_COMMAND SENSOR, SAVE_CONFIG)
//   validate   on-line estimates of the flashed image against the fitted rig model,
//              and the off-line reference on the same images
//   campaign   all of it on a built-in default, with the table
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "calibration.h"
#include "io/input_error.h"
#include "peak_fit.h"
#include "reference.h"
#include "ss411/adc_images.h"
#include "ss411/detector.h"
#include "ss411/frames.h"

namespace fs = std::filesystem;
using iss::cal::CalParams;
using iss::cal::FitMode;
using iss::cal::FitResult;
using iss::cal::Measurement;
using iss::optics::SensorParams;
using iss::optics::Vec3;
using nlohmann::json;
using PeakShape = ss411::PeakModel;

namespace {

constexpr double kSysclkHz = 49e6;
constexpr double kTelemetryAtS = 0.1;  // the SENSOR/CONFIG read-back, within the first frame
// The weighted-mean rings of the figures (ss411/error_stats.h), degrees.
constexpr double kRingDeg = 5.0;

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw iss::InputError(fmt::format("{}: cannot open", path));
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}
void spit(const std::string& path, const std::string& text) {
    std::ofstream out(path);
    if (!out) throw iss::InputError(fmt::format("{}: cannot open for writing", path));
    out << text;
}
std::string q(const std::string& s) { return "'" + s + "'"; }

// Runs a command; a status outside `ok` is an error naming the log.
void run(const std::string& cmd, const std::string& log, std::initializer_list<int> ok = {0}) {
    const int st = std::system((cmd + " >" + q(log) + " 2>&1").c_str());
    const int rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    for (int k : ok)
        if (rc == k) return;
    throw std::runtime_error(fmt::format("'{}' failed with status {} (log: {})", cmd, rc, log));
}

// Where the tools are: next to this binary in the build tree, unless given.
struct Tools {
    std::string iss;    // build/iss8051/iss8051
    std::string image;  // build/firmware/asm/ss411_asm.ihx
};
Tools default_tools(const char* argv0) {
    const fs::path self = fs::weakly_canonical(fs::path(argv0));
    const fs::path build = self.parent_path().parent_path();
    return {(build / "iss8051" / "iss8051").string(), (build / "firmware" / "asm" / "ss411_asm.ihx").string()};
}

// A flashed image needs the symbol files of its source next to it (same stem) for
// --dump-images and the stage markers.
void copy_symbols(const std::string& from_image, const std::string& to_image) {
    const fs::path src(from_image), dst(to_image);
    for (const char* ext : {".map", ".cdb", ".noi", ".rst", ".mem", ".lk"}) {
        const fs::path s = fs::path(src).replace_extension(ext);
        if (fs::exists(s)) fs::copy_file(s, fs::path(dst).replace_extension(ext), fs::copy_options::overwrite_existing);
    }
}

SensorParams sensor_from_fields(const json& f, SensorParams base) {
    base.h = f.at("h").get<double>();
    base.rho_x = f.at("rho_x").get<double>();
    base.rho_y = f.at("rho_y").get<double>();
    base.psi = f.at("psi").get<double>();
    base.phi = f.at("phi").get<double>();
    base.n_glass = f.at("n_glass").get<double>();
    base.pitch = f.at("pitch").get<double>();
    base.d_x = f.at("d_x").get<double>();
    base.d_y = f.at("d_y").get<double>();
    base.seam_shift_px = f.value("seam_px", 0.0);
    return base;
}

// The constants as the firmware holds them (IEEE single).
SensorParams as_float(SensorParams p) {
    for (double* v : {&p.h, &p.rho_x, &p.rho_y, &p.psi, &p.phi, &p.n_glass, &p.pitch, &p.d_x, &p.d_y, &p.seam_shift_px})
        *v = static_cast<double>(static_cast<float>(*v));
    return p;
}

// The constants as the firmware's floats, each printed so that it reads back as that float
// (9 digits of the double itself may round to the neighbouring float: the read-back check
// then failed on about one campaign in several).
std::string sensor_command(const SensorParams& d) {
    const SensorParams p = as_float(d);
    return fmt::format("APP_COMMAND id=6 h={:.9g} rho_x={:.9g} rho_y={:.9g} psi={:.9g} phi={:.9g} n_glass={:.9g} "
                       "pitch={:.9g} d_x={:.9g} d_y={:.9g} seam_px={:.9g}",
                       p.h, p.rho_x, p.rho_y, p.psi, p.phi, p.n_glass, p.pitch, p.d_x, p.d_y, p.seam_shift_px);
}

// The PEAK_MODEL item (docs/ICD.md): the coefficients rounded to the firmware's floats,
// and the NLSQ's K = c1 / c4, E = c2 - K c5, F = 1 - K, U_MAX^2 derived from those in
// double, then rounded (the firmware stores what it is sent).
struct PeakItem {
    double e, c4, c5, f, k, umax2, umax, c1, c2;
};
PeakItem peak_item(const PeakShape& m) {
    auto fl = [](double v) { return static_cast<double>(static_cast<float>(v)); };
    PeakItem p{};
    p.c1 = fl(m.c1);
    p.c2 = fl(m.c2);
    p.c4 = fl(m.c4);
    p.c5 = fl(m.c5);
    p.umax = fl(m.umax);
    const double k = p.c1 / p.c4;
    p.k = fl(k);
    p.e = fl(p.c2 - k * p.c5);
    p.f = fl(1 - k);
    p.umax2 = fl(p.umax * p.umax);
    return p;
}
PeakShape as_float(const PeakShape& m) {
    const PeakItem p = peak_item(m);
    return {p.c1, p.c2, p.c4, p.c5, p.umax};
}
std::string peak_command(const PeakShape& m) {
    const PeakItem p = peak_item(m);
    return fmt::format("APP_COMMAND id=9 e={:.9g} c4={:.9g} c5={:.9g} f={:.9g} k={:.9g} umax2={:.9g} umax={:.9g} c1={:.9g} "
                       "c2={:.9g}",
                       p.e, p.c4, p.c5, p.f, p.k, p.umax2, p.umax, p.c1, p.c2);
}
PeakShape peak_from_fields(const json& f) {
    return {f.at("c1").get<double>(), f.at("c2").get<double>(), f.at("c4").get<double>(), f.at("c5").get<double>(),
            f.at("umax").get<double>()};
}
// What the firmware holds equals what peak_item sends (all nine values).
bool peak_fields_match(const json& f, const PeakShape& m) {
    const PeakItem p = peak_item(m);
    return f.at("e").get<double>() == p.e && f.at("c4").get<double>() == p.c4 && f.at("c5").get<double>() == p.c5 &&
           f.at("f").get<double>() == p.f && f.at("k").get<double>() == p.k && f.at("umax2").get<double>() == p.umax2 &&
           f.at("umax").get<double>() == p.umax && f.at("c1").get<double>() == p.c1 && f.at("c2").get<double>() == p.c2;
}

// ---------------------------------------------------------------- collect

struct Collected {
    std::vector<Measurement> points;     // one per scene frame, in frame order
    SensorParams constants;              // as the firmware reported them (APP_TELEMETRY SENSOR)
    PeakShape peak = PeakShape::nominal();  // ... and its peak model (APP_TELEMETRY PEAK_MODEL)
    json peak_fields;
    bool from_flash = false;
    size_t replies = 0;
    double max_reported_m_diff = 0;      // |recovered - reported| m, pixels
    std::map<unsigned, size_t> faults;
};

// Runs the firmware over a frame file: per frame a SYNC at its start and SUN_VECTOR just
// before its end (the bench's default schedule), plus the SENSOR and CONFIG read-back.
Collected collect(const Tools& t, const std::string& image, const std::string& frames_path, double period,
                  const std::string& work, const std::string& tag, uint64_t detector_seed, const std::string& dump,
                  bool ideal_detector = false, const std::string& detector_seam = "") {
    const iss::FrameSet set = iss::read_frames(frames_path);
    const size_t n = set.frames.size();
    std::vector<iss::rig::Joints> joints;
    if (const std::string* j = set.meta_value("joints")) joints = iss::rig::parse_joints_header(*j);
    if (!joints.empty() && joints.size() != n)
        throw iss::InputError(fmt::format("{}: @joints has {} settings for {} frames", frames_path, joints.size(), n));

    const std::string script = work + "/" + tag + ".nsp", report = work + "/" + tag + "-report.json";
    spit(script, fmt::format("# ss411_cal collect: one measurement per frame, the constants read back\n"
                             "per-frame SYNC\nper-frame offset {:.3f}ms SUN_VECTOR\n"
                             "at {}ms APP_TELEMETRY id=3\nat {}ms APP_TELEMETRY id=1\nat {}ms APP_TELEMETRY id=4\n",
                             (period - 0.012) * 1e3, kTelemetryAtS * 1e3, kTelemetryAtS * 1e3 + 5, kTelemetryAtS * 1e3 + 10));
    const auto cycles = static_cast<uint64_t>(kSysclkHz * period * (static_cast<double>(n) + 0.05));
    std::string cmd = fmt::format("{} run {} --frames {} --frame-period {} --max-cycles {} --quiet --report {} --nsp-script {} "
                                  "--detector-seed {}",
                                  q(t.iss), q(image), q(frames_path), period, cycles, q(report), q(script), detector_seed);
    if (!dump.empty()) cmd += " --dump-images " + q(dump);
    if (ideal_detector) cmd += " --ideal-detector";
    if (!detector_seam.empty()) cmd += " --detector-seam " + q(detector_seam);
    run(cmd, work + "/" + tag + "-run.log", {0, 3});

    const json r = json::parse(slurp(report));
    Collected c;
    bool have_constants = false;
    for (const json& p : r.at("packets")) {
        if (p.value("dir", "") != "from_chip" || !p.value("matched", false) || !p.contains("fields")) continue;
        const std::string cmdname = p.value("command", "");
        const json& f = p["fields"];
        if (cmdname == "APP_TELEMETRY" && f.value("id", 0) == 3) {
            c.constants = sensor_from_fields(f, SensorParams{});
            have_constants = true;
        } else if (cmdname == "APP_TELEMETRY" && f.value("id", 0) == 1) {
            c.from_flash = f.value("from_flash", 0) == 1;
        } else if (cmdname == "APP_TELEMETRY" && f.value("id", 0) == 4) {
            c.peak = peak_from_fields(f);
            c.peak_fields = f;
        }
    }
    if (!have_constants) throw std::runtime_error(fmt::format("{}: no SENSOR read-back in the run", report));

    c.points.resize(n);
    for (size_t i = 0; i < n; ++i) {
        c.points[i].index = i;
        if (!joints.empty()) c.points[i].joints = joints[i];
        if (set.frames[i].sun) c.points[i].truth = iss::optics::from_truth(*set.frames[i].sun);
    }
    std::map<uint64_t, bool> seen_fw_frame;
    for (const json& p : r.at("packets")) {
        if (p.value("dir", "") != "from_chip" || p.value("command", "") != "SUN_VECTOR" || !p.contains("fields") ||
            !p.value("matched", false))
            continue;
        ++c.replies;
        const json& f = p["fields"];
        if (!p.contains("scene_frame")) continue;  // no acquisition behind it (before the first)
        const uint64_t fw = f.at("frame").get<uint64_t>();
        if (seen_fw_frame[fw]) continue;  // the same measurement reported again
        seen_fw_frame[fw] = true;
        const size_t k = p["scene_frame"].get<size_t>();
        if (k >= n) continue;
        Measurement& m = c.points[k];
        const unsigned fault = f.at("fault").get<unsigned>();
        ++c.faults[fault];
        m.valid = (f.at("status").get<unsigned>() & 1) && fault == 0;
        m.image_type = f.at("image_type").get<int>();
        m.acquisition = fw;
        if (!m.valid) continue;
        m.estimate = iss::optics::normalized({f.at("x").get<double>(), f.at("y").get<double>(), f.at("z").get<double>()});
        if (f.contains("m_x")) {
            m.reported_m_x = f["m_x"].get<double>();
            m.reported_m_y = f["m_y"].get<double>();
        }
        // Eqs. 15-16 inverted with the constants the firmware used: the pair positions.
        const auto pos = iss::cal::positions_from_sun(c.constants, m.estimate);
        if (!pos) {
            m.valid = false;
            continue;
        }
        m.m_x = (*pos)[0];
        m.m_y = (*pos)[1];
        if (!std::isnan(m.reported_m_x))
            c.max_reported_m_diff = std::max({c.max_reported_m_diff, std::abs(m.m_x - m.reported_m_x), std::abs(m.m_y - m.reported_m_y)});
    }
    return c;
}

// ---------------------------------------------------------------- upload

struct Uploaded {
    std::string image;
    SensorParams readback;
    json peak_readback;
    bool acked = false;
};

// APP_COMMAND SENSOR with the fitted constants, SAVE_CONFIG, then the read-back; the
// flash at the stop is the new image (its configuration page holds the constants).
Uploaded upload(const Tools& t, const std::string& image, const SensorParams& s, const PeakShape& peak,
                const std::string& work, const std::string& out_image, unsigned sun_q8 = 0) {
    const std::string script = work + "/upload.nsp", report = work + "/upload-report.json";
    spit(script, fmt::format("# ss411_cal upload: the fitted sensor constants and peak model, saved to flash\n"
                             "at 100ms {}\nat 120ms {}\nat 150ms APP_COMMAND id=4 timeout=200ms\nat 400ms APP_TELEMETRY id=3\n"
                             "at 410ms APP_TELEMETRY id=4\n{}",
                             sensor_command(s), peak_command(peak),
                             sun_q8 ? fmt::format("at 130ms APP_COMMAND id=10 sun_q8={}\n", sun_q8) : std::string()));
    const auto cycles = static_cast<uint64_t>(kSysclkHz * 0.5);
    run(fmt::format("{} run {} --board --quiet --nsp-script {} --max-cycles {} --report {} --flash-out {}", q(t.iss), q(image),
                    q(script), cycles, q(report), q(out_image)),
        work + "/upload-run.log", {0, 3});
    copy_symbols(image, out_image);
    const json r = json::parse(slurp(report));
    Uploaded u;
    u.image = out_image;
    int acks = 0;
    bool have = false;
    for (const json& p : r.at("packets")) {
        if (p.value("dir", "") != "to_chip") continue;
        const std::string txt = p.value("text", "");
        if (txt.find("APP_COMMAND") != std::string::npos && p.value("reply", "") == "ack") ++acks;
    }
    for (const json& p : r.at("packets"))
        if (p.value("dir", "") == "from_chip" && p.value("command", "") == "APP_TELEMETRY" && p.contains("fields")) {
            if (p["fields"].value("id", 0) == 3) {
                u.readback = sensor_from_fields(p["fields"], SensorParams{});
                have = true;
            } else if (p["fields"].value("id", 0) == 4) {
                u.peak_readback = p["fields"];
            }
        }
    const int sent = sun_q8 ? 4 : 3;
    u.acked = acks == sent && have && !u.peak_readback.is_null();
    if (!u.acked) throw std::runtime_error(fmt::format("upload: {} of {} commands acknowledged (report {})", acks, sent, report));
    return u;
}

// ---------------------------------------------------------------- the line shape

// The unit's line shape from its calibration images (docs/CALIBRATION.md "Line shape"):
// in each ADC image of the calibration run, the four lines where the firmware's fit puts
// them (the off-line reference with the constants and peak model the firmware ran with:
// its background and pair positions, +- half the spacing; the reference has no residual
// check, so a unit whose lines the nominal model fits too poorly for the firmware's
// check still gives them); every line whose +-kWindow
// pixel window is inside the array, clear of the other lines' windows and of the joint
// at 127.5, enters the joint fit of the shared shape with each line's own position and
// amplitude (iss::peakfit::fit_shape_from_images: no truth, no geometry).
struct ShapeResult {
    iss::peakfit::ImageShapeFit fit;
    PeakShape model;             // the fitted coefficients (double)
    size_t images = 0, lines = 0;
    double fwhm_px = 0;          // of the fitted model
    double start_rms = 0;        // rms residual (counts) of the start model, positions and amplitudes fitted
};
constexpr int kShapeWindow = 4;

// The image behind each point of a run: the acquisition its estimate came from, or (no
// estimate: a fault) the last acquisition of its scene frame.
std::vector<const ss411::AdcRecord*> image_per_point(const std::vector<Measurement>& pts, const std::vector<ss411::AdcRecord>& ims) {
    std::map<uint64_t, const ss411::AdcRecord*> by_acq, by_frame;
    for (const auto& im : ims) {
        by_acq[im.index] = &im;
        by_frame[im.frame] = &im;
    }
    std::vector<const ss411::AdcRecord*> out(pts.size(), nullptr);
    for (size_t i = 0; i < pts.size(); ++i) {
        auto it = pts[i].acquisition ? by_acq.find(pts[i].acquisition) : by_acq.end();
        if (it == by_acq.end()) it = by_frame.find(pts[i].index);
        if (it != by_acq.end() && it != by_frame.end()) out[i] = it->second;
    }
    return out;
}

double model_fwhm(const iss::peakfit::PeakModel& m) {
    double lo = 0, hi = m.umax;  // I(0) = 1, decreasing to 0 at umax
    for (int i = 0; i < 60; ++i) {
        const double mid = (lo + hi) / 2;
        (m.value(mid) > 0.5 ? lo : hi) = mid;
    }
    return 2 * lo;
}

iss::peakfit::PeakModel to_fit_model(const PeakShape& p) {
    iss::peakfit::PeakModel m;
    m.c = {p.c1, p.c2, 1, p.c4, p.c5, 1};
    m.umax = p.umax;
    return m;
}

// ---------------------------------------------------------------- the sun's line brightness

// The unit's sun_q8 (the stray-light rule's K, docs/ICD.md) from its calibration images:
// the firmware keeps a set of lines only when its dimmer line lies within a window around
// K x exposure x fall-off, so each image (one sun, no stray light) is accepted for an
// interval of K. The off-line reference (the same algorithm) finds it: a scan in 5 % steps
// for one accepted K, then bisection of both ends to 0.2 %. The unit's K is the median of
// the intervals' geometric centres, which puts its sun lines where the nominal unit's
// are in the window. 0 when no image is accepted for any K.
unsigned estimate_sun_q8(const std::vector<Measurement>& pts, const std::string& images_path, const SensorParams& constants,
                         const PeakShape& peak, size_t max_images = 120) {
    const auto records = ss411::read_adc_images(images_path);
    const auto ims = image_per_point(pts, records);
    ss411::Params rp;
    rp.sensor = constants;
    rp.peak = peak;
    auto ok = [&](const ss411::AdcRecord& im, double k) {
        rp.sun_q8 = static_cast<unsigned>(std::lround(std::clamp(k, 1.0, 65535.0)));
        return ss411::process(im.codes, rp, ss411::Precision::Double, im.exposure_us).valid();
    };
    std::vector<double> centres;
    for (const ss411::AdcRecord* im : ims) {
        if (!im || im->exposure_us == 0) continue;
        if (centres.size() == max_images) break;
        double hit = 0;
        for (double k = 200; k < 65535; k *= 1.05)
            if (ok(*im, k)) {
                hit = k;
                break;
            }
        if (hit == 0) continue;
        double lo_out = hit / 1.05, lo_in = hit, hi_in = hit, hi_out = hit * 1.5;
        while (ok(*im, hi_out) && hi_out < 65535) hi_out *= 1.5;
        while (lo_in / lo_out > 1.002) {
            const double m = std::sqrt(lo_in * lo_out);
            (ok(*im, m) ? lo_in : lo_out) = m;
        }
        while (hi_out / hi_in > 1.002) {
            const double m = std::sqrt(hi_in * hi_out);
            (ok(*im, m) ? hi_in : hi_out) = m;
        }
        centres.push_back(std::sqrt(lo_in * hi_in));
    }
    if (centres.empty()) return 0;
    std::nth_element(centres.begin(), centres.begin() + centres.size() / 2, centres.end());
    return static_cast<unsigned>(std::lround(centres[centres.size() / 2]));
}

ShapeResult fit_unit_shape(const std::vector<Measurement>& pts, const std::string& images_path, const SensorParams& constants,
                           const PeakShape& start, unsigned sun_q8) {
    const auto records = ss411::read_adc_images(images_path);
    const auto ims = image_per_point(pts, records);
    ss411::Params rp;
    rp.sun_q8 = sun_q8;
    rp.sensor = constants;
    rp.peak = start;
    const double sx = 2 * constants.d_x / (constants.pitch * std::cos(constants.psi));
    const double sy = 2 * constants.d_y / (constants.pitch * std::sin(constants.psi));
    std::vector<iss::peakfit::ImageLine> lines;
    ShapeResult r;
    for (const ss411::AdcRecord* imp : ims) {
        if (!imp) continue;
        const ss411::AdcRecord& im = *imp;
        const ss411::Result res = ss411::process(im.codes, rp, ss411::Precision::Double, im.exposure_us);
        if (!res.valid()) continue;
        ++r.images;
        const std::array<double, 4> c{res.m_x - sx / 2, res.m_x + sx / 2, res.m_y - sy / 2, res.m_y + sy / 2};
        for (int j = 0; j < 4; ++j) {
            const int first = static_cast<int>(std::lround(c[j])) - kShapeWindow, last = first + 2 * kShapeWindow;
            bool clear = first >= 0 && last <= 255 && !(first <= 127 && last >= 128);
            for (int o = 0; o < 4 && clear; ++o)
                if (o != j && std::abs(c[o] - c[j]) < 2 * kShapeWindow + 1) clear = false;
            if (!clear) continue;
            iss::peakfit::ImageLine l;
            l.first = first;
            for (int k = first; k <= last; ++k)
                l.y.push_back(static_cast<double>(im.codes[static_cast<size_t>(k)]) - static_cast<double>(res.bg));
            l.position = c[j];
            l.amplitude = std::max(1.0, l.y[static_cast<size_t>(kShapeWindow)]);
            lines.push_back(std::move(l));
        }
    }
    r.lines = lines.size();
    if (lines.size() < 20) throw std::runtime_error(fmt::format("line shape: only {} isolated lines in {}", lines.size(), images_path));
    // the start model's own residual (positions and amplitudes fitted, the shape held)
    const auto held = iss::peakfit::fit_shape_from_images(lines, to_fit_model(start), start.umax, start.umax, 0);
    r.start_rms = held.rms_counts;
    r.fit = iss::peakfit::fit_shape_from_images(lines, to_fit_model(start), 0.6, kShapeWindow - 0.05);
    if (!r.fit.valid || !iss::peakfit::line_shape_ok(r.fit.model))
        throw std::runtime_error("line shape: no valid model (positive denominator and numerator inside the support)");
    r.model = {r.fit.model.c[0], r.fit.model.c[1], r.fit.model.c[3], r.fit.model.c[4], r.fit.model.umax};
    r.fwhm_px = model_fwhm(r.fit.model);
    return r;
}

// What the firmware would have measured with `constants` and `peak` (the off-line
// reference on the run's images): the measurements with the reference's estimate and
// pair positions instead (m_x, m_y as the NLSQ found them when constants has no seam
// correction, as in the calibration run), valid where the reference has a fix.
std::vector<Measurement> reprocessed(const std::vector<Measurement>& pts, const std::string& images_path,
                                     const SensorParams& constants, const PeakShape& peak, unsigned sun_q8) {
    ss411::Params rp;
    rp.sun_q8 = sun_q8;
    rp.sensor = constants;
    rp.peak = peak;
    const auto records = ss411::read_adc_images(images_path);
    const auto ims = image_per_point(pts, records);
    std::vector<Measurement> out = pts;
    for (size_t i = 0; i < out.size(); ++i) {
        Measurement& m = out[i];
        m.valid = false;
        if (!ims[i]) continue;
        const ss411::Result res = ss411::process(ims[i]->codes, rp, ss411::Precision::Double, ims[i]->exposure_us);
        m.valid = res.valid();
        if (!m.valid) continue;
        m.estimate = res.s0;
        m.m_x = res.m_x;
        m.m_y = res.m_y;
        m.image_type = res.type;
    }
    return out;
}

// ---------------------------------------------------------------- figures

iss::optics::ErrorStats stats_of(const std::vector<Measurement>& m, const std::vector<double>& err,
                                 const std::vector<Vec3>& truth) {
    std::vector<iss::optics::ErrorSample> s;
    for (size_t i = 0; i < m.size(); ++i)
        if (!std::isnan(err[i])) s.push_back({truth[i], err[i]});
    return iss::optics::error_stats(s, kRingDeg);
}

json stats_json(const iss::optics::ErrorStats& s) {
    return {{"count", s.count},       {"mean_deg", s.mean_deg}, {"weighted_mean_deg", s.weighted_mean_deg},
            {"rms_deg", s.rms_deg},   {"median_deg", s.median_deg}, {"p95_deg", s.p95_deg},
            {"max_deg", s.max_deg}};
}

json params_json(const CalParams& p, const std::array<double, iss::cal::kParamCount>* sigma) {
    json j = json::object();
    const auto v = iss::cal::to_vector(p);
    for (size_t k = 0; k < iss::cal::kParamCount; ++k) {
        j[iss::cal::param_names()[k]] = {{"value", v[k]}, {"unit", iss::cal::param_units()[k]}};
        if (sigma) j[iss::cal::param_names()[k]]["sigma"] = (*sigma)[k];
    }
    return j;
}

CalParams params_from_json(const json& j, CalParams base) {
    auto v = iss::cal::to_vector(base);
    for (size_t k = 0; k < iss::cal::kParamCount; ++k)
        if (j.contains(iss::cal::param_names()[k])) v[k] = j[iss::cal::param_names()[k]].at("value").get<double>();
    return iss::cal::from_vector(v, base);
}

// The seam (paper Figure 14a): the y pair position error (measured m_y minus what the
// model gives for the truth) binned by m_y; and the residual by m_y.
json seam_table(const std::vector<Measurement>& m, const SensorParams& s, const std::vector<Vec3>& truth,
                const std::vector<double>& residual) {
    constexpr int kBins = 16;
    std::array<double, kBins> sum{}, sum2{}, res{};
    std::array<int, kBins> cnt{};
    for (size_t i = 0; i < m.size(); ++i) {
        if (!m[i].valid || std::isnan(residual[i])) continue;
        const auto pos = iss::cal::positions_from_sun(s, truth[i]);
        if (!pos) continue;
        const int b = std::clamp(static_cast<int>(m[i].m_y / (256.0 / kBins)), 0, kBins - 1);
        const double d = m[i].m_y - (*pos)[1];
        sum[b] += d;
        sum2[b] += d * d;
        res[b] += residual[i];
        ++cnt[b];
    }
    json rows = json::array();
    for (int b = 0; b < kBins; ++b) {
        if (!cnt[b]) continue;
        const double mean = sum[b] / cnt[b];
        rows.push_back({{"m_y_from", b * 256.0 / kBins}, {"m_y_to", (b + 1) * 256.0 / kBins}, {"count", cnt[b]},
                        {"m_y_error_px", mean}, {"m_y_error_sd_px", std::sqrt(std::max(0.0, sum2[b] / cnt[b] - mean * mean))},
                        {"residual_deg", res[b] / cnt[b]}});
    }
    return rows;
}

void print_seam(const json& rows, const std::string& title) {
    fmt::print("{}\n  {:>11} {:>5} {:>14} {:>10} {:>13}\n", title, "m_y (px)", "n", "m_y error (px)", "sd (px)", "residual (deg)");
    for (const json& r : rows)
        fmt::print("  {:5.0f}-{:<5.0f} {:5} {:+14.4f} {:10.4f} {:13.4f}\n", r["m_y_from"].get<double>(), r["m_y_to"].get<double>(),
                   r["count"].get<int>(), r["m_y_error_px"].get<double>(), r["m_y_error_sd_px"].get<double>(),
                   r["residual_deg"].get<double>());
}

// The y pair spacing (paper Figure 14b): centroids of the two y lines in the ADC images
// behind the valid estimates (background = the image median, a +-3 pixel window around
// each true line), minus the true spacing, binned by the pair's mean position. Only
// images whose x lines are clear of the windows.
// "corrected": the same with the seam correction of `seam_px` applied to the centroids
// (a centroid at or above 127.5 moved by it, as the firmware moves its lines).
json spacing_table(const std::vector<Measurement>& m, const iss::FrameSet& set, const std::string& images_path,
                   double seam_px) {
    constexpr int kHalf = 3, kBins = 32;
    constexpr double kClear = 2 * kHalf + 3.0;
    std::map<uint64_t, const Measurement*> by_acq;
    for (const Measurement& p : m)
        if (p.valid && p.acquisition) by_acq[p.acquisition] = &p;
    std::array<double, kBins> sum{}, sum2{}, sumc{}, sumc2{};
    std::array<int, kBins> cnt{};
    for (const auto& im : ss411::read_adc_images(images_path)) {
        const auto it = by_acq.find(im.index);
        if (it == by_acq.end() || !set.frames[it->second->index].lines) continue;
        const auto& l = *set.frames[it->second->index].lines;
        if (std::min({std::abs(l[0] - l[2]), std::abs(l[0] - l[3]), std::abs(l[1] - l[2]), std::abs(l[1] - l[3])}) < kClear)
            continue;
        std::array<uint16_t, 256> sorted = im.codes;
        std::nth_element(sorted.begin(), sorted.begin() + 128, sorted.end());
        const double bg = sorted[128];
        std::array<double, 2> c{};
        bool ok = true;
        for (int j = 0; j < 2; ++j) {
            const int centre = static_cast<int>(std::lround(l[2 + j]));
            if (centre - kHalf < 0 || centre + kHalf > 255) ok = false;
            double w = 0, wx = 0;
            for (int k = std::max(0, centre - kHalf); k <= std::min(255, centre + kHalf); ++k) {
                const double v = std::max(0.0, im.codes[static_cast<size_t>(k)] - bg);
                w += v;
                wx += v * k;
            }
            if (w <= 0) ok = false;
            c[j] = w > 0 ? wx / w : 0;
        }
        if (!ok) continue;
        const double mean = (l[2] + l[3]) / 2, d = (c[1] - c[0]) - (l[3] - l[2]);
        for (double& cj : c)
            if (cj >= 127.5) cj += seam_px;
        const double dc = (c[1] - c[0]) - (l[3] - l[2]);
        const int b = std::clamp(static_cast<int>(mean / (256.0 / kBins)), 0, kBins - 1);
        sum[b] += d;
        sum2[b] += d * d;
        sumc[b] += dc;
        sumc2[b] += dc * dc;
        ++cnt[b];
    }
    json rows = json::array();
    for (int b = 0; b < kBins; ++b) {
        if (!cnt[b]) continue;
        const double mean = sum[b] / cnt[b], mc = sumc[b] / cnt[b];
        rows.push_back({{"y_from", b * 256.0 / kBins}, {"y_to", (b + 1) * 256.0 / kBins}, {"count", cnt[b]},
                        {"spacing_error_px", mean}, {"sd_px", std::sqrt(std::max(0.0, sum2[b] / cnt[b] - mean * mean))},
                        {"corrected_px", mc}, {"corrected_sd_px", std::sqrt(std::max(0.0, sumc2[b] / cnt[b] - mc * mc))}});
    }
    return rows;
}

// Per-point CSV for the residual map (scripts/plot_calibration.py).
void write_points(const std::string& path, const std::vector<Measurement>& m, const std::vector<Vec3>& truth,
                  const std::vector<double>& err) {
    std::string s = "index,q1,q2,truth_x,truth_y,truth_z,m_x,m_y,error_deg\n";
    for (size_t i = 0; i < m.size(); ++i) {
        if (std::isnan(err[i])) continue;
        s += fmt::format("{},{},{},{:.9f},{:.9f},{:.9f},{:.5f},{:.5f},{:.6f}\n", i, m[i].joints ? m[i].joints->q1 : NAN,
                         m[i].joints ? m[i].joints->q2 : NAN, truth[i].x, truth[i].y, truth[i].z, m[i].m_x, m[i].m_y, err[i]);
    }
    spit(path, s);
}

void print_params(const CalParams& fitted, const std::array<double, iss::cal::kParamCount>& sigma,
                  const std::array<bool, iss::cal::kParamCount>& fitted_mask, const std::optional<CalParams>& truth) {
    const auto v = iss::cal::to_vector(fitted);
    std::optional<std::array<double, iss::cal::kParamCount>> t;
    if (truth) t = iss::cal::to_vector(*truth);
    fmt::print("  {:6} {:>15} {:>12} {:>15} {:>9}  unit\n", "param", "fitted", "1-sigma", truth ? "true" : "", truth ? "dev/sig" : "");
    for (size_t k = 0; k < iss::cal::kParamCount; ++k) {
        if (!fitted_mask[k]) continue;
        fmt::print("  {:6} {:+15.8e} {:12.3e}", iss::cal::param_names()[k], v[k], sigma[k]);
        if (t) fmt::print(" {:+15.8e} {:+9.2f}", (*t)[k], sigma[k] > 0 ? (v[k] - (*t)[k]) / sigma[k] : NAN);
        fmt::print("  {}\n", iss::cal::param_units()[k]);
    }
}

// The truth of a simulated frame file: the unit's sensor (@sensor) and the rig (@rig).
std::optional<CalParams> truth_of(const iss::FrameSet& set) {
    const auto s = set.sensor();
    const std::string* r = set.meta_value("rig");
    if (!s || !r) return std::nullopt;
    return CalParams{*s, iss::rig::parse_lab_header(*r).lab};
}

std::array<char, 2> axes_of(const iss::FrameSet& set, const std::array<char, 2>& fallback) {
    if (const std::string* r = set.meta_value("rig")) return iss::rig::parse_lab_header(*r).axes;
    return fallback;
}

// ---------------------------------------------------------------- the campaign

struct CampaignOptions {
    std::string work = "build/cal";
    std::string rig_path;              // default: the built-in rig
    unsigned calibration = 400, validation = 100;
    uint64_t seed = 411;               // the unit and its frames
    double perturb = 1.0;
    double period = 0.15;
    uint64_t detector_seed = 1;
    double check_cal = 0, check_val = 0, check_ref = 0;  // figures to assert (0: none)
    bool ideal_detector = false;       // noiseless, no fixed pattern, no seam (for comparison)
    bool fit_seam = true;              // the seam offset is fitted and uploaded (else it stays 0)
    bool fit_shape = true;             // the line shape is fitted from the calibration images and uploaded
    double slit_width_um = 0;          // frames generate --slit-width (0: the generator's default)
    std::string detector_seam;         // iss8051 run --detector-seam (empty: the default seam)
    double check_truth = 0;            // validation vs the true direction (simulation), deg
    double check_sigmas = 0;           // every fitted parameter within this many sigma of the truth
    std::string json_out;
    std::string cal_frames, val_frames;  // frame files from elsewhere instead of the generated ones
};

iss::rig::Rig default_rig() {
    iss::rig::Rig r;
    r.axes = {'y', 'x'};
    // A best-effort alignment (Table 4 magnitudes): lamp 1 mrad off the centre of
    // rotation, sensor a centimetre off it, a few mrad of tip-tilt.
    r.lab.r1x = 1.2e-3;
    r.lab.r1y = -0.8e-3;
    r.lab.r2 = {6.0e-3, -9.0e-3, 1.2e-2};
    r.lab.eta1 = 3.0e-3;
    r.lab.eta2 = -2.0e-3;
    r.repeatability_deg = 0.002;
    r.fov_deg = 68.0;
    return r;
}

int campaign(const Tools& t, const CampaignOptions& o) {
    fs::create_directories(o.work);
    const std::string w = o.work;
    std::string rig_path = o.rig_path;
    if (rig_path.empty()) {
        rig_path = w + "/rig.json";
        spit(rig_path, default_rig().to_json());
    }
    const iss::rig::Rig rig = iss::rig::Rig::read(rig_path);

    // 1. Frames: the unit (perturbed at o.perturb sigma) on the rig over two sequences.
    std::string cal_frames = o.cal_frames, val_frames = o.val_frames;
    if (cal_frames.empty() || val_frames.empty()) {
        const auto cal_seq = iss::rig::random_sequence(rig, o.calibration, o.seed * 2 + 1);
        const auto val_seq = iss::rig::random_sequence(rig, o.validation, o.seed * 2 + 2);
        spit(w + "/calibration.joints", iss::rig::format_sequence(cal_seq));
        spit(w + "/validation.joints", iss::rig::format_sequence(val_seq));
        for (const char* tag : {"calibration", "validation"}) {
            const std::string f = w + "/" + tag + ".frames";
            run(fmt::format("{} frames generate --rig {} --joints {} --perturb {} --seed {} --out {}{}", q(t.iss), q(rig_path),
                            q(w + "/" + tag + ".joints"), o.perturb, o.seed, q(f),
                            o.slit_width_um > 0 ? fmt::format(" --slit-width {}", o.slit_width_um) : std::string()),
                w + "/" + tag + "-generate.log");
        }
        cal_frames = w + "/calibration.frames";
        val_frames = w + "/validation.frames";
    }
    const iss::FrameSet cal_set = iss::read_frames(cal_frames);
    std::optional<CalParams> truth = truth_of(cal_set);
    // The seam is the detector model's (SeamParams), not the frames' optics.
    if (truth && !o.ideal_detector) truth->sensor.seam_shift_px = iss::SeamParams{}.shift_px;
    if (truth && !o.detector_seam.empty()) {
        const auto c = o.detector_seam.find_last_of(',');
        const auto b = o.detector_seam.find_last_of(',', c - 1);
        truth->sensor.seam_shift_px = std::stod(o.detector_seam.substr(b + 1, c - b - 1));
    }
    const auto axes = axes_of(cal_set, rig.axes);
    fmt::print("== SS-411 calibration campaign (paper: Laboratory testing, eq. 23, Table 4) ==\n");
    fmt::print("unit: {}\n", cal_set.sensor() ? cal_set.sensor()->to_string() : std::string("(not stated)"));
    fmt::print("detector: {}\n", o.ideal_detector ? "ideal (no noise, no fixed pattern, no seam)" : "TSL1402R model: noise, fixed pattern, seam");
    fmt::print("rig: {}\n", cal_set.meta_value("rig") ? *cal_set.meta_value("rig") : std::string("(none: truth vectors)"));

    // 2. Calibration: on-line estimates with the stock constants, the fit.
    const Collected cal = collect(t, t.image, cal_frames, o.period, w, "calibration", o.detector_seed,
                                  w + "/calibration-images.txt", o.ideal_detector, o.detector_seam);
    const bool rig_mode = cal.points.empty() || cal.points[0].joints.has_value();
    CalParams start{cal.constants, {}};
    const FitMode mode = rig_mode ? FitMode::Rig : FitMode::Truth;
    // 2a. Geometry with the shape the firmware ran with (the nominal one), then the unit's
    // line shape from the calibration images, then the geometry again on the pair
    // positions the fitted shape gives (the off-line reference on the same images).
    // A unit whose lines the nominal model fits too poorly may have no on-line fix at all
    // (the firmware's residual check, fault 9): then only the images serve.
    std::optional<FitResult> fr0;
    size_t online_fixes = 0;
    for (const Measurement& m : cal.points) online_fixes += m.valid;
    if (online_fixes >= 2 * iss::cal::kParamCount || !o.fit_shape)
        fr0 = iss::cal::fit(cal.points, axes, mode, start, o.fit_seam);
    const std::string cal_images = w + "/calibration-images.txt";
    std::optional<ShapeResult> shape;
    PeakShape peak = cal.peak;
    std::vector<Measurement> calp = cal.points;
    std::optional<FitResult> fr_nom_off;  // the nominal shape off-line (the reference on the images)
    // The sun's line brightness (K) before anything that runs the reference on the images.
    const unsigned sun_q8 = estimate_sun_q8(cal.points, cal_images, cal.constants, cal.peak);
    const unsigned sun_used = sun_q8 ? sun_q8 : ss411::Params{}.sun_q8;
    fmt::print("sun line brightness (sun_q8, APP_COMMAND SUN_LINE): {} from the calibration images (nominal {})\n", sun_q8,
               ss411::Params{}.sun_q8);
    if (o.fit_shape) {
        shape = fit_unit_shape(cal.points, cal_images, cal.constants, cal.peak, sun_used);
        peak = as_float(shape->model);
        calp = reprocessed(cal.points, cal_images, cal.constants, peak, sun_used);
        try {
            fr_nom_off = iss::cal::fit(reprocessed(cal.points, cal_images, cal.constants, cal.peak, sun_used), axes, mode, start, o.fit_seam);
        } catch (const std::exception&) {
        }
    }
    const FitResult fr = shape ? iss::cal::fit(calp, axes, mode, start, o.fit_seam) : *fr0;
    std::vector<double> before = iss::cal::errors_against(cal.points, axes, rig_mode ? std::optional<iss::rig::LabParams>(iss::rig::LabParams{}) : std::nullopt);
    std::vector<Vec3> before_truth(cal.points.size());
    for (size_t i = 0; i < cal.points.size(); ++i)
        before_truth[i] = rig_mode && cal.points[i].joints ? iss::rig::sun_in_sensor(axes, {}, *cal.points[i].joints)
                                                           : cal.points[i].truth.value_or(Vec3{0, 0, 1});
    const auto st_before = stats_of(cal.points, before, before_truth);
    write_points(w + "/calibration-residuals.csv", calp, fr.model_truth, fr.residual_deg);
    fmt::print("\ncalibration: {} points, {} fixes used; firmware constants {} ; m recovered vs reported max {:.2e} px\n",
               cal.points.size(), fr.used, cal.from_flash ? "from flash" : "built in", cal.max_reported_m_diff);
    fmt::print("fit ({} parameters, Eigen LevenbergMarquardt): status {}, {} iterations, cond(J^T J) {:.2e}\n",
               std::count(fr.fitted.begin(), fr.fitted.end(), true), fr.status, fr.iterations, fr.condition);
    print_params(fr.params, fr.sigma, fr.fitted, truth);
    if (shape) {
        const auto& f = shape->fit;
        fmt::print("line shape (eq. 18) from {} isolated lines in {} calibration images, jointly with each line's position and "
                   "amplitude ({} rounds):\n"
                   "  fitted: c1 {:+.6e} c2 {:+.6e} c4 {:+.6e} c5 {:+.6e} U_MAX {:.4f} px, FWHM {:.3f} px (nominal model {:.3f})\n"
                   "  pixel residual rms {:.2f} counts (the firmware's model, positions and amplitudes fitted: {:.2f})\n"
                   "  geometry fit with the nominal shape: residual {:.4f} deg on the {} on-line fixes, {:.4f} off-line; "
                   "refitted on the fitted shape's positions: {:.4f}\n",
                   shape->lines, shape->images, f.rounds, shape->model.c1, shape->model.c2, shape->model.c4, shape->model.c5,
                   shape->model.umax, shape->fwhm_px, model_fwhm(to_fit_model(cal.peak)), f.rms_counts, shape->start_rms,
                   fr0 ? fr0->stats.weighted_mean_deg : NAN, online_fixes,
                   fr_nom_off ? fr_nom_off->stats.weighted_mean_deg : NAN, fr.stats.weighted_mean_deg);
    }

    // 3. Upload, save, restart.
    const SensorParams uploaded = as_float(fr.params.sensor);
    const Uploaded up = upload(t, t.image, fr.params.sensor, peak, w, w + "/ss411_cal.ihx", sun_q8);
    const bool readback_ok = peak_fields_match(up.peak_readback, peak) && up.readback.h == uploaded.h && up.readback.rho_x == uploaded.rho_x &&
                             up.readback.rho_y == uploaded.rho_y && up.readback.psi == uploaded.psi &&
                             up.readback.phi == uploaded.phi && up.readback.seam_shift_px == uploaded.seam_shift_px;

    // 4. Validation on the flashed image after a restart (a new run from its flash).
    const std::string dump = w + "/validation-images.txt";
    const Collected val = collect(t, up.image, val_frames, o.period, w, "validation", o.detector_seed + 1, dump, o.ideal_detector, o.detector_seam);
    const bool val_constants_ok = !val.peak_fields.is_null() && peak_fields_match(val.peak_fields, peak) &&
                                  val.constants.h == uploaded.h && val.constants.rho_x == uploaded.rho_x &&
                                  val.constants.psi == uploaded.psi && val.constants.phi == uploaded.phi &&
                                  val.constants.seam_shift_px == uploaded.seam_shift_px;
    const iss::FrameSet val_set = iss::read_frames(val_frames);
    const bool val_rig = !val.points.empty() && val.points[0].joints.has_value();
    // Lab view: truth from the joints through the fitted lab parameters.
    const auto lab_err = iss::cal::errors_against(val.points, axes, val_rig ? std::optional(fr.params.lab) : std::nullopt);
    std::vector<Vec3> lab_truth(val.points.size());
    for (size_t i = 0; i < val.points.size(); ++i)
        lab_truth[i] = val_rig ? iss::rig::sun_in_sensor(axes, fr.params.lab, *val.points[i].joints)
                               : val.points[i].truth.value_or(Vec3{0, 0, 1});
    const auto st_val = stats_of(val.points, lab_err, lab_truth);
    // Simulation view: against the true direction of each frame.
    const auto true_err = iss::cal::errors_against(val.points, axes, std::nullopt);
    std::vector<Vec3> true_dirs(val.points.size());
    for (size_t i = 0; i < val.points.size(); ++i) true_dirs[i] = val.points[i].truth.value_or(Vec3{0, 0, 1});
    const auto st_val_true = stats_of(val.points, true_err, true_dirs);
    write_points(w + "/validation-errors.csv", val.points, lab_truth, lab_err);

    // 5. Off-line reference (the firmware's algorithm on the host, double) on the
    // validation images with the uploaded constants, against the on-line estimates.
    ss411::Params rp;
    rp.sensor = uploaded;
    rp.peak = peak;
    rp.sun_q8 = sun_used;
    const auto images = ss411::read_adc_images(dump);
    std::map<uint64_t, const ss411::AdcRecord*> by_fw;
    for (const auto& im : images) by_fw[im.index] = &im;
    double ref_max = 0, ref_sum = 0;
    size_t ref_n = 0, ref_missing = 0;
    {
        const json r = json::parse(slurp(w + "/validation-report.json"));
        for (const json& p : r.at("packets")) {
            if (p.value("dir", "") != "from_chip" || p.value("command", "") != "SUN_VECTOR" || !p.contains("fields")) continue;
            const json& f = p["fields"];
            if (!(f.at("status").get<unsigned>() & 1)) continue;
            const auto it = by_fw.find(f.at("frame").get<uint64_t>());
            if (it == by_fw.end()) continue;
            const ss411::Result res = ss411::process(it->second->codes, rp, ss411::Precision::Double, it->second->exposure_us);
            if (!res.valid()) {
                ++ref_missing;
                continue;
            }
            const Vec3 on{f["x"].get<double>(), f["y"].get<double>(), f["z"].get<double>()};
            const double d = iss::optics::angle_between_deg(iss::optics::normalized(on), res.s0);
            ref_max = std::max(ref_max, d);
            ref_sum += d;
            ++ref_n;
        }
    }

    // The nominal shape's validation, off-line: the validation images through the
    // reference with the nominal peak model and the constants fitted on it (what the
    // unit would do without its line shape), against the rig fitted on it.
    std::optional<iss::optics::ErrorStats> val_nom_off;
    if (fr_nom_off) {
        const auto vn = reprocessed(val.points, dump, as_float(fr_nom_off->params.sensor), cal.peak, sun_used);
        const auto err = iss::cal::errors_against(vn, axes, val_rig ? std::optional(fr_nom_off->params.lab) : std::nullopt);
        std::vector<Vec3> tr(vn.size());
        for (size_t i = 0; i < vn.size(); ++i)
            tr[i] = val_rig ? iss::rig::sun_in_sensor(axes, fr_nom_off->params.lab, *vn[i].joints) : vn[i].truth.value_or(Vec3{0, 0, 1});
        val_nom_off = stats_of(vn, err, tr);
    }

    // 6. The seam (Figure 14a) in the calibration residuals.
    const json seam_fit = seam_table(calp, fr.params.sensor, fr.model_truth, fr.residual_deg);
    json seam_true;
    if (truth) {
        std::vector<Vec3> tr(cal.points.size());
        for (size_t i = 0; i < cal.points.size(); ++i) tr[i] = cal.points[i].truth.value_or(Vec3{0, 0, 1});
        seam_true = seam_table(calp, truth->sensor, tr, fr.residual_deg);
    }

    const json spacing = spacing_table(cal.points, cal_set, w + "/calibration-images.txt", fr.params.sensor.seam_shift_px);

    // Simulation only: the five sensor parameters fitted against the true directions of
    // the same calibration points (no lab parameters to absorb the seam in), applied
    // off-line to the validation points' pair positions.
    std::optional<FitResult> oracle;
    std::optional<iss::optics::ErrorStats> oracle_val;
    if (rig_mode && truth) {
        oracle = iss::cal::fit(calp, axes, FitMode::Truth, start, o.fit_seam);
        std::vector<iss::optics::ErrorSample> s;
        for (const Measurement& m : val.points) {
            if (!m.valid || !m.truth) continue;
            const auto e = iss::cal::sun_from_fit_positions(oracle->params.sensor, m.m_x, m.m_y);
            if (e) s.push_back({*m.truth, iss::optics::angle_between_deg(*e, *m.truth)});
        }
        oracle_val = iss::optics::error_stats(s, kRingDeg);
    }

    fmt::print("\n== Results (degrees; solid-angle weighted mean as the paper) ==\n");
    fmt::print("  {:48} {:>8} {:>8} {:>8} {:>8}  {}\n", "", "w.mean", "rms", "p95", "max", "paper / target");
    auto row = [](const std::string& name, const iss::optics::ErrorStats& s, const std::string& note) {
        fmt::print("  {:48} {:8.4f} {:8.4f} {:8.4f} {:8.4f}  {}\n", name, s.weighted_mean_deg, s.rms_deg, s.p95_deg, s.max_deg, note);
    };
    row(fmt::format("calibration, stock constants ({} pts)", st_before.count), st_before, "");
    if (shape && fr0) row("calibration residual, nominal line shape, on-line", fr0->stats, "(before the shape fit)");
    if (shape && !fr0) fmt::print("  calibration, nominal line shape, on-line: {} fixes of {} (no fit)\n", online_fixes, cal.points.size());
    if (fr_nom_off) row("calibration residual, nominal shape, off-line", fr_nom_off->stats, "(the reference on the images)");
    if (val_nom_off) row("validation off-line, nominal shape and its fit", *val_nom_off, "(vs the fitted rig)");
    row(fmt::format("calibration residual, fitted ({} pts)", fr.stats.count), fr.stats, "0.12 / <= 0.04");
    row(fmt::format("validation on-line vs fitted {} ({} pts)", val_rig ? "rig" : "truth", st_val.count), st_val, "0.16 / <= 0.05");
    row(fmt::format("validation on-line vs true direction"), st_val_true, "(simulation only)");
    if (oracle) {
        row("simulation: 5-parameter fit vs true directions", oracle->stats, "(no lab parameters)");
        row("... its constants on the validation points", *oracle_val, "(vs true direction)");
    }
    fmt::print("  off-line reference vs on-line: {} images, max {:.6f} deg, mean {:.6f} (paper: < 0.001){}\n", ref_n, ref_max,
               ref_n ? ref_sum / ref_n : NAN, ref_missing ? fmt::format(", {} without an off-line fix", ref_missing) : "");
    fmt::print("  upload: ACKed, SENSOR read back {}; after restart the firmware reports {} constants ({})\n",
               readback_ok ? "equal to the float constants" : "DIFFERENT", val.from_flash ? "flash" : "built-in",
               val_constants_ok ? "the uploaded ones" : "NOT the uploaded ones");
    fmt::print("  faults: calibration");
    for (const auto& [k, v] : cal.faults) fmt::print(" {}:{}", k, v);
    fmt::print("; validation");
    for (const auto& [k, v] : val.faults) fmt::print(" {}:{}", k, v);
    fmt::print("\n\n");
    print_seam(seam_fit, "seam (paper Figure 14a): y pair position error against the fitted model, by m_y");
    if (truth) print_seam(seam_true, "... and against the unit's true constants and directions (simulation)");
    fmt::print("y pair spacing (paper Figure 14b): line centroids in the calibration images minus the true spacing,\n"
               "before and after the fitted seam correction ({:+.4f} px)\n"
               "  {:>11} {:>5} {:>18} {:>8} {:>16} {:>8}\n",
               fr.params.sensor.seam_shift_px, "mean y (px)", "n", "spacing error (px)", "sd (px)", "corrected (px)", "sd (px)");
    for (const json& r : spacing)
        fmt::print("  {:5.0f}-{:<5.0f} {:5} {:+18.4f} {:8.4f} {:+16.4f} {:8.4f}\n", r["y_from"].get<double>(), r["y_to"].get<double>(),
                   r["count"].get<int>(), r["spacing_error_px"].get<double>(), r["sd_px"].get<double>(),
                   r["corrected_px"].get<double>(), r["corrected_sd_px"].get<double>());

    json out = {{"rig", json::parse(rig.to_json())},
                {"calibration",
                 {{"frames", cal_frames},
                  {"points", cal.points.size()},
                  {"used", fr.used},
                  {"fit_status", fr.status},
                  {"iterations", fr.iterations},
                  {"condition", fr.condition},
                  {"stock", stats_json(st_before)},
                  {"residual", stats_json(fr.stats)},
                  {"fitted", params_json(fr.params, &fr.sigma)},
                  {"online_fixes", online_fixes},
                  {"residual_nominal_shape", fr0 ? stats_json(fr0->stats) : json()},
                  {"residual_nominal_shape_offline", fr_nom_off ? stats_json(fr_nom_off->stats) : json()}}},
                {"validation",
                 {{"frames", val_frames},
                  {"points", val.points.size()},
                  {"vs_fitted_rig", stats_json(st_val)},
                  {"vs_truth", stats_json(st_val_true)},
                  {"from_flash", val.from_flash},
                  {"constants_uploaded", val_constants_ok}}},
                {"offline_reference", {{"images", ref_n}, {"max_deg", ref_max}, {"missing", ref_missing}}},
                {"seam", {{"fitted", seam_fit}, {"true", seam_true}, {"spacing", spacing}}}};
    if (truth) out["truth"] = params_json(*truth, nullptr);
    {
        const PeakItem pi = peak_item(peak);
        out["sun_q8"] = sun_q8;
        out["peak_model"] = {{"fitted", shape.has_value()}, {"c1", pi.c1}, {"c2", pi.c2}, {"c4", pi.c4}, {"c5", pi.c5},
                             {"umax", pi.umax}, {"k", pi.k}, {"e", pi.e}, {"f", pi.f}, {"umax2", pi.umax2}};
        if (shape)
            out["peak_model"].update({{"lines", shape->lines}, {"images", shape->images}, {"fwhm_px", shape->fwhm_px},
                                      {"rms_counts", shape->fit.rms_counts}, {"nominal_rms_counts", shape->start_rms},
                                      {"rounds", shape->fit.rounds}});
    }
    if (oracle)
        out["simulation_sensor_only"] = {{"residual", stats_json(oracle->stats)},
                                         {"validation_vs_truth", stats_json(*oracle_val)},
                                         {"fitted", params_json(oracle->params, &oracle->sigma)}};
    spit(o.json_out.empty() ? w + "/campaign.json" : o.json_out, out.dump(1) + "\n");

    int rc = 0;
    auto check = [&](double limit, double v, const char* what) {
        if (limit > 0 && !(v <= limit)) {
            fmt::print(stderr, "ss411_cal: {} {:.5f} deg exceeds {:.5f}\n", what, v, limit);
            rc = 1;
        }
    };
    check(o.check_cal, fr.stats.weighted_mean_deg, "calibration residual");
    check(o.check_val, st_val.weighted_mean_deg, "validation error");
    check(o.check_ref, ref_max, "off-line vs on-line");
    check(o.check_truth, st_val_true.weighted_mean_deg, "validation error vs the true direction");
    if (o.check_sigmas > 0 && truth) {
        const auto v = iss::cal::to_vector(fr.params), t = iss::cal::to_vector(*truth);
        for (size_t k = 0; k < iss::cal::kParamCount; ++k)
            // Not the seam: its "truth" (the detector's geometric shift) is not the offset
            // the firmware's fit sees (docs/CALIBRATION.md).
            if (fr.fitted[k] && k != iss::cal::kSeamParam && !(std::abs(v[k] - t[k]) <= o.check_sigmas * fr.sigma[k])) {
                fmt::print(stderr, "ss411_cal: {} is {:.1f} sigma from the truth (limit {})\n", iss::cal::param_names()[k],
                           std::abs(v[k] - t[k]) / fr.sigma[k], o.check_sigmas);
                rc = 1;
            }
    }
    if ((o.check_cal > 0 || o.check_val > 0) && !(readback_ok && val_constants_ok && val.from_flash)) {
        fmt::print(stderr, "ss411_cal: the uploaded constants are not what the flashed firmware uses\n");
        rc = 1;
    }
    if (o.check_ref > 0 && (ref_n < val.points.size() / 2 || ref_missing)) {
        fmt::print(stderr, "ss411_cal: off-line reference compared on {} images ({} without a fix)\n", ref_n, ref_missing);
        rc = 1;
    }
    return rc;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"ss411_cal: SS-411 calibration and validation on the test rig (docs/CALIBRATION.md)"};
    app.require_subcommand(1);
    Tools tools = default_tools(argv[0]);
    app.add_option("--iss", tools.iss, "the simulator (default: next to this tool in the build tree)");
    app.add_option("--image", tools.image, "the firmware image (default build/firmware/asm/ss411_asm.ihx)");

    // sequence
    auto* seq = app.add_subcommand("sequence", "joint angles spread uniformly in solid angle over the rig's field");
    std::string rig_path, out;
    unsigned count = 400;
    uint64_t seed = 1;
    seq->add_option("--rig", rig_path, "rig file (JSON); default: the built-in rig");
    seq->add_option("--count", count, "number of settings")->check(CLI::Range(1u, 100000u));
    seq->add_option("--seed", seed, "seed (use different seeds for calibration and validation)");
    seq->add_option("--out", out, "sequence file")->required();

    // collect
    auto* col = app.add_subcommand("collect", "run the firmware over a frame file, write the on-line estimates (CSV)");
    std::string frames, work = "build/cal";
    double period = 0.15;
    uint64_t det_seed = 1;
    std::string dump;
    col->add_option("--frames", frames, "frame file with truth (and @joints for rig data)")->required();
    col->add_option("--frame-period", period, "seconds per frame (default 0.15)");
    col->add_option("--detector-seed", det_seed, "detector noise seed");
    col->add_option("--dump-images", dump, "also write the ADC images");
    col->add_option("--work", work, "folder for the run's files (default build/cal)");
    col->add_option("--out", out, "measurement file (CSV)")->required();

    // fit
    auto* fitc = app.add_subcommand("fit", "fit the twelve parameters to a measurement file");
    std::string meas, json_out, residuals, axes_s = "yx", mode_s = "auto";
    fitc->add_option("--measurements", meas, "measurement file (CSV: ss411_cal collect, or lab data)")->required();
    fitc->add_option("--axes", axes_s, "platform axes, outer first (default yx: K = R_y(q1) R_x(q2))");
    fitc->add_option("--mode", mode_s, "rig (12 parameters, truth from the joints), truth (5 sensor parameters), auto")
        ->check(CLI::IsMember({"rig", "truth", "auto"}));
    fitc->add_option("--json", json_out, "fitted values and uncertainties (JSON)");
    fitc->add_option("--residuals", residuals, "per-point residuals (CSV)");

    // upload
    auto* upc = app.add_subcommand("upload", "send fitted sensor constants (APP_COMMAND SENSOR), save, write the flashed image");
    std::string fit_json;
    upc->add_option("--fit", fit_json, "fit result (ss411_cal fit --json, or a campaign's JSON: then its peak model too)")->required();
    upc->add_option("--out", out, "the flashed image (.ihx)")->required();
    upc->add_option("--work", work, "folder for the run's files (default build/cal)");

    // campaign
    auto* camp = app.add_subcommand("campaign", "generate, calibrate, upload, validate on the built-in default; print the table");
    CampaignOptions co;
    camp->add_option("--work", co.work, "folder for every file of the campaign (default build/cal)");
    camp->add_option("--rig", co.rig_path, "rig file (default: the built-in rig, written to WORK/rig.json)");
    camp->add_option("--calibration", co.calibration, "calibration points (default 400)")->check(CLI::Range(10u, 100000u));
    camp->add_option("--validation", co.validation, "validation points (default 100)")->check(CLI::Range(5u, 100000u));
    camp->add_option("--seed", co.seed, "seed of the unit and the sequences (default 411)");
    camp->add_option("--perturb", co.perturb, "assembly tolerances of the unit, sigmas (default 1)");
    camp->add_option("--frame-period", co.period, "seconds per frame (default 0.15)");
    camp->add_option("--detector-seed", co.detector_seed, "detector noise seed (validation uses the next)");
    camp->add_option("--calibration-frames", co.cal_frames, "use this frame file (from elsewhere) for calibration");
    camp->add_option("--validation-frames", co.val_frames, "use this frame file (from elsewhere) for validation");
    camp->add_option("--check-calibration", co.check_cal, "exit 1 if the weighted calibration residual exceeds this (deg)");
    camp->add_option("--check-validation", co.check_val, "exit 1 if the weighted validation error exceeds this (deg)");
    camp->add_option("--check-reference", co.check_ref, "exit 1 if off-line and on-line differ by more than this (deg)");
    camp->add_flag("--ideal-detector", co.ideal_detector, "a noiseless detector without fixed pattern or seam (to measure their share)");
    camp->add_option("--detector-seam", co.detector_seam, "the simulated detector's seam GAIN,OFFSET_V,SHIFT_PX,ELONGATION_PX (iss8051 run --detector-seam)");
    camp->add_flag("--no-seam{false}", co.fit_seam, "do not fit the seam offset (the firmware's seam correction stays off)");
    camp->add_flag("--no-shape{false}", co.fit_shape, "do not fit the line shape (the firmware keeps its nominal peak model)");
    camp->add_option("--slit-width", co.slit_width_um, "the unit's slit width, micrometres (frames generate --slit-width; "
                     "default 135: 3.0 px lines; 52: 1.3 px)")->check(CLI::Range(1.0, 1000.0));
    camp->add_option("--check-truth", co.check_truth, "exit 1 if the weighted validation error vs the true direction exceeds this (deg; simulation)");
    camp->add_option("--check-sigmas", co.check_sigmas, "exit 1 if a fitted sensor or lab parameter (not the seam) is further than this many sigma from the truth (simulation)");
    camp->add_option("--json", co.json_out, "the campaign's figures (default WORK/campaign.json)");

    CLI11_PARSE(app, argc, argv);
    try {
        if (*seq) {
            const iss::rig::Rig rig = rig_path.empty() ? default_rig() : iss::rig::Rig::read(rig_path);
            spit(out, iss::rig::format_sequence(iss::rig::random_sequence(rig, count, seed)));
            fmt::print("wrote {} joint settings to {}\n", count, out);
        } else if (*col) {
            fs::create_directories(work);
            const Collected c = collect(tools, tools.image, frames, period, work, "collect", det_seed, dump);
            spit(out, iss::cal::format_measurements(c.points));
            size_t valid = 0;
            for (const auto& m : c.points) valid += m.valid;
            fmt::print("{} frames, {} fixes; constants the firmware used: {}\nwrote {}\n", c.points.size(), valid,
                       c.constants.to_string(), out);
        } else if (*fitc) {
            std::vector<Measurement> m = iss::cal::read_measurements(meas);
            if (axes_s.size() != 2) throw iss::InputError("--axes: two letters, outer axis first");
            const std::array<char, 2> axes{axes_s[0], axes_s[1]};
            for (auto& p : m)  // estimates without positions: eqs. 15-16 inverted with the nominal constants
                if (p.valid && std::isnan(p.m_x)) {
                    const auto pos = iss::cal::positions_from_sun(SensorParams{}, p.estimate);
                    if (!pos) p.valid = false;
                    else {
                        p.m_x = (*pos)[0];
                        p.m_y = (*pos)[1];
                    }
                }
            const bool rig_mode = mode_s == "rig" || (mode_s == "auto" && m[0].joints.has_value());
            const FitResult fr = iss::cal::fit(m, axes, rig_mode ? FitMode::Rig : FitMode::Truth, CalParams{});
            fmt::print("fit: {} points used, status {}, {} iterations; residual weighted mean {:.4f} deg, rms {:.4f}, max {:.4f}\n",
                       fr.used, fr.status, fr.iterations, fr.stats.weighted_mean_deg, fr.rms_deg, fr.stats.max_deg);
            print_params(fr.params, fr.sigma, fr.fitted, std::nullopt);
            if (!json_out.empty())
                spit(json_out, json{{"fitted", params_json(fr.params, &fr.sigma)}, {"residual", stats_json(fr.stats)}}.dump(1) + "\n");
            if (!residuals.empty()) write_points(residuals, m, fr.model_truth, fr.residual_deg);
        } else if (*upc) {
            fs::create_directories(work);
            const json fj = json::parse(slurp(fit_json));
            const json& fitted = fj.contains("calibration") ? fj["calibration"].at("fitted") : fj.at("fitted");
            const CalParams p = params_from_json(fitted, CalParams{});
            // a campaign's JSON carries the unit's peak model; a plain fit's does not
            PeakShape pk = PeakShape::nominal();
            if (fj.contains("peak_model")) pk = peak_from_fields(fj["peak_model"]);
            // ... and the unit's sun line brightness (0: none measured, the firmware's stays)
            const unsigned sun = fj.value("sun_q8", 0u);
            const Uploaded u = upload(tools, tools.image, p.sensor, pk, work, out, sun);
            fmt::print("uploaded and saved: {}\nread back: {}\n", u.image, u.readback.to_string());
        } else if (*camp) {
            return campaign(tools, co);
        }
    } catch (const iss::InputError& e) {
        fmt::print(stderr, "ss411_cal: error: {}\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        fmt::print(stderr, "ss411_cal: {}\n", e.what());
        return 3;
    }
    return 0;
}
