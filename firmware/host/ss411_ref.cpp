// ss411_ref: the off-line SS-411 processing chain on the host (the firmware's algorithm
// sources in double or float), applied to ADC images the simulator dumped
// (--images) or to frame files rendered through the detector model (--frames).
// Prints one line per image (--per-frame) and the error statistics against truth.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "ss411/adc_images.h"
#include "ss411/detector.h"
#include "ss411/frames.h"
#include "reference.h"
#include "ss411/sensor_board.h"

namespace {

struct NullLight : iss::LightSource {
    iss::PixelIrradiance e{};
    const iss::PixelIrradiance& irradiance(double) override { return e; }
    std::optional<iss::SunTruth> truth(double) const override { return std::nullopt; }
    size_t frame_index(double) const override { return 0; }
};

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"ss411_ref: the SS-411 algorithms on the host (the off-line reference)"};
    std::string images_path, frames_path, json_path, precision = "double";
    bool per_frame = false, ideal = false;
    uint64_t seed = 1;
    double target_v = 2.1;
    ss411::Params params;
    auto* src = app.add_option_group("input");
    src->add_option("--images", images_path, "ADC image file (iss8051 run --dump-images)");
    src->add_option("--frames", frames_path, "frame file, rendered through the detector model");
    src->require_option(1);
    app.add_option("--precision", precision, "double (the reference) or float")
        ->check(CLI::IsMember({"double", "float"}));
    app.add_option("--iterations", params.max_iter, "NLSQ iteration cap")->check(CLI::Range(1, 255));
    app.add_option("--tolerance", params.tol_px, "NLSQ exit tolerance, pixels")->check(CLI::PositiveNumber);
    app.add_option("--peak-pct", params.peak_pct, "segmentation threshold, % of the image peak")
        ->check(CLI::Range(1, 99));
    app.add_option("--dip-pct", params.dip_pct, "segmentation dip, % below the peak")->check(CLI::Range(1, 99));
    app.add_flag("--paper-assignment", params.paper_assignment,
                 "the paper's cases alone (ss_assign: no fix beyond four peaks) instead of the firmware's stray-light rule");
    app.add_option("--sun-q8", params.sun_q8, "the sun's line: ADC counts per us at normal incidence x 256 (the flash configuration's sun_q8)")
        ->check(CLI::Range(1, 65535));
    app.add_flag("--ideal-detector", ideal, "--frames: a perfect detector (no noise, no fixed pattern)");
    app.add_option("--detector-seed", seed, "--frames: detector noise seed");
    app.add_option("--peak-volts", target_v, "--frames: exposure that puts the brightest pixel this far above dark");
    app.add_flag("--per-frame", per_frame, "one line per image");
    app.add_option("--json", json_path, "per-image results and the statistics as JSON");
    CLI11_PARSE(app, argc, argv);
    const auto prec = precision == "double" ? ss411::Precision::Double : ss411::Precision::Float;

    std::vector<ss411::AdcRecord> recs;
    try {
        if (!images_path.empty()) {
            recs = ss411::read_adc_images(images_path);
        } else {
            const iss::FrameSet set = iss::read_frames(frames_path);
            if (auto s = set.sensor()) params.sensor = *s;
            NullLight light;
            iss::DetectorParams dp = ideal ? iss::DetectorParams::ideal() : iss::DetectorParams{};
            dp.seed = seed;
            iss::Detector det(light, dp);
            det.set_conditions(3.3, 25.0);
            for (size_t i = 0; i < set.frames.size(); ++i) {
                const auto& f = set.frames[i];
                double emax = 0;
                for (double v : f.e) emax = std::max(emax, v);
                const double t = emax > 0 ? target_v / (dp.responsivity * emax) : 1e-3;
                ss411::AdcRecord r;
                r.index = i + 1;
                r.frame = i;
                r.exposure_us = static_cast<unsigned>(std::lround(t * 1e6));
                if (f.sun) r.sun = iss::optics::from_truth(*f.sun);
                r.codes = iss::adc_codes(det.render(f.e, t, i));
                recs.push_back(r);
            }
        }
    } catch (const std::exception& e) {
        fmt::print(stderr, "ss411_ref: {}\n", e.what());
        return 2;
    }

    std::vector<ss411::ErrorSample> samples;
    std::map<std::string, size_t> faults;
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& r : recs) {
        const ss411::Result res = ss411::process(r.codes, params, prec, r.exposure_us);
        double err = NAN;
        if (res.valid() && r.sun) {
            err = iss::optics::angle_between_deg(res.s0, *r.sun);
            samples.push_back({*r.sun, err});
        }
        faults[ss411::fault_name(res.fault)]++;
        if (per_frame)
            fmt::print("{:5} frame {:4} type {:3} it {:2} peaks {} {:9} m=({:9.4f},{:9.4f}) s0=({:+.6f},{:+.6f},{:+.6f}) "
                       "err {:.4f} deg\n",
                       r.index, r.frame, res.type, res.iterations, res.peaks, ss411::fault_name(res.fault), res.m_x,
                       res.m_y, res.s0.x, res.s0.y, res.s0.z, err);
        nlohmann::json row = {{"index", r.index}, {"frame", r.frame}, {"fault", ss411::fault_name(res.fault)},
                              {"type", res.type}, {"iterations", res.iterations}, {"peaks", res.peaks},
                              {"m_x", res.m_x}, {"m_y", res.m_y}, {"rms", res.rms},
                              {"s0", {res.s0.x, res.s0.y, res.s0.z}}};
        if (!std::isnan(err)) row["error_deg"] = err;
        rows.push_back(row);
    }
    const ss411::ErrorStats st = ss411::error_stats(samples);
    fmt::print("ss411_ref ({}): {} images, {} fixes", precision, recs.size(), faults["ok"]);
    for (const auto& [k, n] : faults)
        if (k != "ok") fmt::print(", {} {}", n, k);
    if (st.count == 0)  // no statistics of nothing: "mean 0" would read as a perfect sensor
        fmt::print("\nerror vs truth: no fix with a truth to compare against\n");
    else
        fmt::print("\nerror vs truth over {} fixes: mean {:.4f} deg, solid-angle weighted {:.4f}, rms {:.4f}, median {:.4f}, "
                   "95% {:.4f}, max {:.4f}\n",
                   st.count, st.mean_deg, st.weighted_mean_deg, st.rms_deg, st.median_deg, st.p95_deg, st.max_deg);
    if (!json_path.empty()) {
        std::ofstream out(json_path);
        if (!out) {
            fmt::print(stderr, "ss411_ref: {}: cannot open for writing\n", json_path);
            return 2;
        }
        out << nlohmann::json{{"precision", precision},
                              {"images", rows},
                              {"stats", st.count == 0 ? nlohmann::json{{"count", 0}}  // no figures of nothing
                                                      : nlohmann::json{{"count", st.count},
                                                                       {"mean_deg", st.mean_deg},
                                                                       {"weighted_mean_deg", st.weighted_mean_deg},
                                                                       {"rms_deg", st.rms_deg},
                                                                       {"median_deg", st.median_deg},
                                                                       {"p95_deg", st.p95_deg},
                                                                       {"max_deg", st.max_deg}}}}
                   .dump(1)
            << "\n";
    }
    return 0;
}
