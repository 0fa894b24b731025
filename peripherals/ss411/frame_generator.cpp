// Frame sets rendered from the optical scene (`iss8051 frames generate`, traces/README.md).
#include "ss411/frame_generator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>

#include "ss411/rig.h"
#include "ss411/scene.h"

namespace iss {

namespace {

using optics::Vec3;

// Independent random streams of one seed: adding frames of one kind never moves another.
enum Stream : uint64_t { kStreamDirections = 1, kStreamUnit = 2, kStreamStray = 3, kStreamNoise = 4, kStreamOverlap = 5, kStreamRig = 6 };

constexpr unsigned kMaxGrid = 1000;
constexpr size_t kMaxFrames = kMaxFileFrames;  // what a frame file may hold (frames.h), so the reader takes it
constexpr double kMaxFovDeg = 89.9;
constexpr unsigned kPlacementTries = 100'000;  // per overlap frame
constexpr double kGlintMinSeparationDeg = 2.0;
constexpr double kEarthVisibleMarginDeg = 5.0;  // keep at least this much of the Earth in front
constexpr double kSunClearOfEarthDeg = 1.0;     // no eclipses

Vec3 random_in_cone(optics::Rng& rng, double fov_deg) {
    // Uniform in solid angle: cos(theta) uniform over [cos(fov), 1].
    const double cos_t = 1.0 - rng.uniform() * (1.0 - std::cos(fov_deg * optics::kDegToRad));
    const double theta = std::acos(std::clamp(cos_t, -1.0, 1.0)) / optics::kDegToRad;
    return optics::direction_deg(theta, rng.uniform(0.0, 360.0));
}

Vec3 random_on_sphere(optics::Rng& rng) {
    const double z = rng.uniform(-1.0, 1.0);
    const double a = rng.uniform(0.0, 2 * optics::kPi);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {r * std::cos(a), r * std::sin(a), z};
}

void check(bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument(what);
}

// Directions whose true lines make image type `type`: on the locus where the two lines
// are within the overlap threshold, uniformly along it in pixel space, inside the cone.
Vec3 overlap_direction(const optics::Optics& o, int type, double fov_deg, optics::Rng& rng) {
    const double lx = o.sensor().lx_px(), ly = o.sensor().ly_px(), thr = o.overlap_threshold_px();
    // m_x - m_y that puts the two lines of the type at separation 0.
    double d0 = 0;
    switch (type) {
    case optics::kOverlapAC: d0 = lx - ly; break;
    case optics::kOverlapBC: d0 = -lx - ly; break;
    case optics::kOverlapAD: d0 = lx + ly; break;
    default: d0 = ly - lx; break;
    }
    for (unsigned i = 0; i < kPlacementTries; ++i) {
        const double sep = rng.uniform(-thr, thr);
        const double m_y = rng.uniform(0.0, kDetectorPixels - 1.0);
        const auto s0 = o.inverse(m_y + d0 + sep, m_y);
        if (!s0 || optics::off_axis_deg(*s0) > fov_deg) continue;
        const auto l = o.lines(*s0);
        if (l && o.image_type(*l) == type) return *s0;
    }
    throw std::invalid_argument(fmt::format("cannot place image type {} frames inside a {} degree field", type, fov_deg));
}

}  // namespace

std::string generator_command(const GenerateOptions& o) {
    std::string s = "iss8051 frames generate";
    if (o.grid) s += fmt::format(" --grid {}", o.grid);
    if (o.random) s += fmt::format(" --random {}", o.random);
    if (o.overlap) s += fmt::format(" --overlap {}", o.overlap);
    s += fmt::format(" --fov {} --seed {} --slit-width {}", o.fov_deg, o.seed, o.slit_width_um);
    const GenerateOptions d;
    if (o.sun_diameter_deg != d.sun_diameter_deg) s += fmt::format(" --sun-diameter {}", o.sun_diameter_deg);
    if (o.limb_darkening) s += " --limb-darkening";
    if (o.diffraction) s += " --diffraction";
    if (o.albedo) s += fmt::format(" --albedo {}", o.albedo);
    if (o.albedo && o.earth_radius_deg != d.earth_radius_deg) s += fmt::format(" --earth-radius {}", o.earth_radius_deg);
    if (o.glint) s += fmt::format(" --glint {}", o.glint);
    if (o.perturb) s += fmt::format(" --perturb {}", o.perturb);
    if (o.noise) s += fmt::format(" --noise {}", o.noise);
    if (!o.rig_path.empty()) s += fmt::format(" --rig {} --joints {}", o.rig_path, o.joints_path);
    return s;
}

FrameSet generate_frames(const GenerateOptions& opt) {
    const bool rig_mode = !opt.rig_path.empty() || !opt.joints_path.empty();
    check(opt.grid || opt.random || opt.overlap || rig_mode, "nothing to generate: give --grid, --random, --overlap or --rig");
    check(!rig_mode || (!opt.rig_path.empty() && !opt.joints_path.empty()), "--rig and --joints go together");
    check(!rig_mode || !(opt.grid || opt.random || opt.overlap), "--rig frames follow the joint sequence: no --grid, --random, --overlap");
    check(opt.fov_deg > 0 && opt.fov_deg <= kMaxFovDeg, fmt::format("--fov must be in (0, {}] degrees", kMaxFovDeg));
    check(opt.grid <= kMaxGrid, fmt::format("--grid must be at most {}", kMaxGrid));
    check(size_t{opt.random} + opt.overlap <= kMaxFrames,
          fmt::format("--random and --overlap: at most {} frames in one file (the frame file limit)", kMaxFrames));
    check(opt.albedo >= 0 && opt.albedo <= 10, "--albedo must be in [0, 10]");
    check(opt.earth_radius_deg > 0 && opt.earth_radius_deg < 90, "--earth-radius must be in (0, 90) degrees");
    check(opt.glint >= 0 && opt.glint <= 10, "--glint must be in [0, 10]");
    check(opt.perturb >= 0 && opt.perturb <= 10, "--perturb must be in [0, 10] sigmas");
    check(opt.noise >= 0 && opt.noise <= 1, "--noise must be in [0, 1]");

    optics::Rng unit_rng(opt.seed, kStreamUnit);
    const optics::SensorParams sensor = optics::perturbed(optics::SensorParams{}, opt.perturb, unit_rng);
    optics::ProfileConfig profile;
    profile.slit_width = opt.slit_width_um * 1e-6;
    profile.sun_diameter_deg = opt.sun_diameter_deg;
    profile.limb_darkening = opt.limb_darkening;
    profile.diffraction = opt.diffraction;
    const optics::Optics o(sensor, profile);  // validates

    std::vector<Vec3> dirs;
    if (opt.grid) {
        // An N x N grid of (u, v) = theta (cos az, sin az) over [-fov, fov]^2, kept inside the cone.
        for (unsigned j = 0; j < opt.grid; ++j)
            for (unsigned i = 0; i < opt.grid; ++i) {
                const double u = opt.grid == 1 ? 0.0 : -opt.fov_deg + 2 * opt.fov_deg * i / (opt.grid - 1);
                const double v = opt.grid == 1 ? 0.0 : -opt.fov_deg + 2 * opt.fov_deg * j / (opt.grid - 1);
                const double theta = std::hypot(u, v);
                if (theta > opt.fov_deg * (1 + 1e-12)) continue;
                Vec3 d = optics::direction_deg(theta, theta > 0 ? std::atan2(v, u) / optics::kDegToRad : 0.0);
                // On the axes, write exact zeros rather than 6e-17.
                if (u == 0) d.x = 0;
                if (v == 0) d.y = 0;
                dirs.push_back(d);
            }
    }
    optics::Rng dir_rng(opt.seed, kStreamDirections);
    for (unsigned i = 0; i < opt.random; ++i) dirs.push_back(random_in_cone(dir_rng, opt.fov_deg));
    optics::Rng overlap_rng(opt.seed, kStreamOverlap);
    for (int type = optics::kOverlapAC; type <= optics::kOverlapBD; ++type)
        for (unsigned i = 0; i < opt.overlap; ++i) dirs.push_back(overlap_direction(o, type, opt.fov_deg, overlap_rng));
    // Rig mode: the lamp direction of eq. 23 at each joint setting as reached.
    std::optional<rig::Rig> the_rig;
    std::vector<rig::Joints> joints;
    if (rig_mode) {
        the_rig = rig::Rig::read(opt.rig_path);
        joints = rig::read_sequence(opt.joints_path);
        check(joints.size() <= kMaxFrames, fmt::format("at most {} joint settings", kMaxFrames));
        optics::Rng rig_rng(opt.seed, kStreamRig);
        for (size_t i = 0; i < joints.size(); ++i) {
            rig::Joints q = joints[i];
            q.q1 += the_rig->repeatability_deg * rig_rng.normal();
            q.q2 += the_rig->repeatability_deg * rig_rng.normal();
            const Vec3 s = rig::sun_in_sensor(the_rig->axes, the_rig->lab, q);
            check(s.z > 1e-6, fmt::format("{}: joint setting {} ({}, {}) puts the lamp behind the sensor face", opt.joints_path,
                                          i + 1, joints[i].q1, joints[i].q2));
            dirs.push_back(s);
        }
    }
    check(!dirs.empty(), "the grid has no point inside the field");
    check(dirs.size() <= kMaxFrames, fmt::format("{} frames asked for: a frame file holds at most {} (split the set)", dirs.size(), kMaxFrames));

    FrameSet set;
    set.set_meta("generator", generator_command(opt));
    set.set_meta("seed", fmt::format("{}", opt.seed));
    set.set_meta("fov_deg", fmt::format("{}", opt.fov_deg));
    set.set_meta("content", fmt::format("grid={} random={} overlap={}", opt.grid, opt.random, opt.overlap));
    set.set_meta("sensor", sensor.to_string());
    set.set_meta("profile", profile.to_string());
    set.set_meta("fwhm_px", fmt::format("{:.4f}", o.fwhm_px()));
    set.set_meta("overlap_threshold_px", fmt::format("{:.4f}", o.overlap_threshold_px()));
    set.set_meta("stray", opt.albedo || opt.glint
                              ? fmt::format("albedo={} earth_radius_deg={} glint={}", opt.albedo, opt.earth_radius_deg, opt.glint)
                              : std::string("none"));
    set.set_meta("noise", opt.noise ? fmt::format("gaussian sigma={}", opt.noise) : std::string("none"));
    if (the_rig) {
        set.set_meta("rig", rig::lab_header(*the_rig));
        set.set_meta("joints", rig::joints_header(joints));
    }

    optics::Rng stray_rng(opt.seed, kStreamStray);
    optics::Rng noise_rng(opt.seed, kStreamNoise);
    const double cos_visible = std::cos((90.0 + opt.earth_radius_deg - kEarthVisibleMarginDeg) * optics::kDegToRad);
    for (const Vec3& sun : dirs) {
        SceneFrame f;
        f.sun = sun;
        if (opt.albedo > 0) {
            Vec3 e;
            do {
                e = random_on_sphere(stray_rng);
            } while (e.z < cos_visible || optics::angle_between_deg(e, sun) < opt.earth_radius_deg + kSunClearOfEarthDeg);
            f.stray.albedo = optics::AlbedoSource{e, opt.albedo, opt.earth_radius_deg};
        }
        if (opt.glint > 0) {
            Vec3 g;
            do {
                g = random_in_cone(stray_rng, opt.fov_deg);
            } while (optics::angle_between_deg(g, sun) < kGlintMinSeparationDeg);
            f.stray.glint = optics::GlintSource{g, opt.glint};
        }
        FrameRecord r;
        r.e = render_frame(o, f);
        if (opt.noise > 0)
            for (double& v : r.e) v = std::max(0.0, v + opt.noise * noise_rng.normal());
        r.sun = optics::to_truth(sun);
        const auto l = o.lines(sun);
        r.lines = l->p;
        r.type = o.image_type(*l);
        r.stray = f.stray;
        set.frames.push_back(std::move(r));
    }
    return set;
}

std::string frames_summary(const FrameSet& set, const std::string& name) {
    std::string s = fmt::format("{}: {} frames\n", name, set.frames.size());
    for (const auto& [k, v] : set.meta) s += fmt::format("  @{} {}\n", k, v);
    std::array<size_t, 5> types{};
    size_t typed = 0, truths = 0, albedo = 0, glint = 0;
    double max_off = 0, peak_lo = 1e300, peak_hi = 0;
    double ax_lo = 1e300, ax_hi = -1e300, ay_lo = 1e300, ay_hi = -1e300;
    for (const FrameRecord& r : set.frames) {
        if (r.type) {
            ++types[static_cast<size_t>(*r.type)];
            ++typed;
        }
        if (r.sun) {
            ++truths;
            max_off = std::max(max_off, optics::off_axis_deg(optics::from_truth(*r.sun)));
            const double ax = std::atan2(r.sun->x, r.sun->z) / optics::kDegToRad;
            const double ay = std::atan2(r.sun->y, r.sun->z) / optics::kDegToRad;
            ax_lo = std::min(ax_lo, ax);
            ax_hi = std::max(ax_hi, ax);
            ay_lo = std::min(ay_lo, ay);
            ay_hi = std::max(ay_hi, ay);
        }
        albedo += r.stray.albedo.has_value();
        glint += r.stray.glint.has_value();
        const double peak = *std::max_element(r.e.begin(), r.e.end());
        peak_lo = std::min(peak_lo, peak);
        peak_hi = std::max(peak_hi, peak);
    }
    if (typed)
        s += fmt::format("  image types: 0: {}  1 (A-C): {}  2 (B-C): {}  3 (A-D): {}  4 (B-D): {}\n", types[0], types[1],
                         types[2], types[3], types[4]);
    if (truths)
        s += fmt::format("  truth in {} frames: up to {:.2f} deg off axis; x tilt {:.2f} to {:.2f} deg, y tilt {:.2f} to {:.2f} deg\n",
                         truths, max_off, ax_lo, ax_hi, ay_lo, ay_hi);
    s += fmt::format("  stray light: albedo in {} frames, glint in {} frames\n", albedo, glint);
    s += fmt::format("  brightest pixel per frame: {:.4f} to {:.4f}\n", peak_lo, peak_hi);
    return s;
}

}  // namespace iss
