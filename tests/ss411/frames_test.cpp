// Frame files (frames.h, traces/README.md), the scene and playback light sources
// (scene.h), `frames generate` / `frames info`, and the committed 800-frame regression set.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "ss411/frames.h"
#include "app/commands.h"
#include "ss411/frame_generator.h"
#include "ss411/scene.h"

namespace iss::test {
namespace {

using namespace iss::optics;

std::string temp_path(const std::string& name) {
    return (std::filesystem::temp_directory_path() / ("iss8051_frames_" + std::to_string(::getpid()) + "_" + name)).string();
}

// Runs `iss8051 <args>` through add_frames_command; returns the exit status it set.
int run_cli(std::vector<std::string> args) {
    CLI::App app{"test"};
    int code = -1;
    add_frames_command(app, code);
    args.insert(args.begin(), "iss8051");
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    try {
        app.parse(static_cast<int>(argv.size()), argv.data());
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : 2;
    }
    return code;
}

std::string header_and(const std::string& frame_lines) {
    std::string zeros;
    for (unsigned i = 0; i < kDetectorPixels; ++i) zeros += " 0";
    std::string s = std::string(kFramesMagic) + "\n@seed 1\n";
    std::istringstream in(frame_lines);
    std::string line;
    while (std::getline(in, line)) {
        // "%Z" stands for 256 zeros.
        const size_t z = line.find("%Z");
        if (z != std::string::npos) line.replace(z, 2, zeros);
        s += line + "\n";
    }
    return s;
}

FrameSet sample_set() {
    FrameSet set;
    set.set_meta("generator", "hand-made");
    set.set_meta("sensor", SensorParams{}.to_string());
    set.set_meta("note", "free text, kept");
    for (int i = 0; i < 3; ++i) {
        FrameRecord r;
        for (unsigned k = 0; k < kDetectorPixels; ++k) r.e[k] = (k * 37 % 101) / 97.0 + i;
        if (i != 1) {
            r.sun = to_truth(direction_deg(10.0 * i + 1, 33.0 * i));
            r.type = i;
            r.lines = std::array<double, 4>{10.1234567, 43.5, 20.25, 31.0 + i};
        }
        if (i == 2) {
            r.stray.albedo = AlbedoSource{direction_deg(120, 10), 0.3, 64.3};
            r.stray.glint = GlintSource{direction_deg(30, 200), 0.125};
        }
        set.frames.push_back(r);
    }
    return set;
}

TEST(Frames, WriteReadRoundTrip) {
    const FrameSet a = sample_set();
    const std::string path = temp_path("roundtrip.frames");
    write_frames(a, path);
    const FrameSet b = read_frames(path);
    std::filesystem::remove(path);
    ASSERT_EQ(b.frames.size(), 3u);
    ASSERT_NE(b.meta_value("note"), nullptr);
    EXPECT_EQ(*b.meta_value("note"), "free text, kept");
    EXPECT_EQ(*b.meta_value("frames"), "3");
    EXPECT_EQ(b.meta[0].first, "generator");
    EXPECT_EQ(b.sensor()->to_string(), SensorParams{}.to_string());
    for (size_t i = 0; i < 3; ++i) {
        const FrameRecord &x = a.frames[i], &y = b.frames[i];
        for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_NEAR(x.e[k], y.e[k], 5.000001e-6) << i << " " << k;
        EXPECT_EQ(x.sun.has_value(), y.sun.has_value());
        if (x.sun) {
            EXPECT_LT(angle_between_deg(from_truth(*x.sun), from_truth(*y.sun)), 1e-9);
            EXPECT_EQ(*x.type, *y.type);
            for (int k = 0; k < 4; ++k) EXPECT_NEAR((*x.lines)[k], (*y.lines)[k], 5e-7);
        }
    }
    const auto& al = b.frames[2].stray.albedo;
    ASSERT_TRUE(al);
    EXPECT_DOUBLE_EQ(al->reflectance, 0.3);
    EXPECT_DOUBLE_EQ(al->radius_deg, 64.3);
    EXPECT_LT(angle_between_deg(al->direction, direction_deg(120, 10)), 1e-6);
    ASSERT_TRUE(b.frames[2].stray.glint);
    EXPECT_DOUBLE_EQ(b.frames[2].stray.glint->intensity, 0.125);
    EXPECT_FALSE(b.frames[0].stray.glint);
    // Writing what was read gives the same text again.
    EXPECT_EQ(format_frames(parse_frames(format_frames(b), "again")), format_frames(b));
}

TEST(Frames, ValuesAreWrittenCompactlyToFiveDecimals) {
    FrameSet set;
    FrameRecord r;
    r.e[0] = 1.0;
    r.e[1] = 0.123456;
    r.e[2] = 4e-6;  // below the resolution
    r.e[3] = 0.5;
    set.frames.push_back(r);
    const std::string text = format_frames(set);
    EXPECT_NE(text.find("frame 0 : 1 0.12346 0 0.5 0 0"), std::string::npos) << text;
    r.e[4] = -1e-3;
    set.frames[0] = r;
    EXPECT_THROW(format_frames(set), FrameFileError);
}

TEST(Frames, CarriageReturnsAndCommentsAreAccepted) {
    std::string text = header_and("# a comment\n\nframe 0 type=0 : %Z\n");
    std::string crlf;
    for (char ch : text) {
        if (ch == '\n') crlf += '\r';
        crlf += ch;
    }
    const FrameSet s = parse_frames(crlf, "crlf.frames");
    ASSERT_EQ(s.frames.size(), 1u);
    EXPECT_EQ(*s.frames[0].type, 0);
}

struct BadCase {
    const char* what;
    std::string text;
    std::string expect;  // substring of the message
};

TEST(Frames, MalformedFilesAreRejectedWithFileAndLine) {
    std::string v255;
    for (int i = 0; i < 255; ++i) v255 += " 0";
    std::string zeros;
    for (int i = 0; i < 256; ++i) zeros += " 0";
    std::string bad_pixel = zeros;
    bad_pixel.replace(2 * 17 + 1, 1, "abc");
    const std::string m = std::string(kFramesMagic) + "\n";
    const BadCase cases[] = {
        {"empty", "", "bad.frames:1: not an iss8051 frame file"},
        {"magic", "# some other file\nframe 0 :" + zeros + "\n", "bad.frames:1: not an iss8051 frame file"},
        {"version", "# iss8051-frames v2\n", "bad.frames:1: unsupported frame file version 'v2'"},
        {"count", m + "@seed 1\nframe 0 :" + v255 + "\n", "bad.frames:3: expected 256 irradiance values, found 255"},
        {"more", m + "frame 0 :" + zeros + " 1\n", "bad.frames:2: expected 256 irradiance values, found 257"},
        {"number", m + "frame 0 :" + bad_pixel + "\n", "bad.frames:2: pixel 17: 'abc' is not a number"},
        {"negative", m + "frame 0 :" + zeros.substr(0, 510) + " -0.5\n", "bad.frames:2: pixel 255: negative irradiance"},
        {"nan", m + "frame 0 :" + zeros.substr(0, 510) + " nan\n", "bad.frames:2: pixel 255: 'nan' is not a number"},
        {"sequence", m + "frame 0 :" + zeros + "\nframe 2 :" + zeros + "\n", "bad.frames:3: frame index 2 out of sequence (expected 1)"},
        {"index", m + "frame x :" + zeros + "\n", "bad.frames:2: frame: 'x' is not a frame index"},
        {"colon", m + "frame 0" + zeros + "\n", "bad.frames:2: '0' is not a field=value"},
        {"no colon", m + "frame 0 type=1\n", "bad.frames:2: missing ':' before the irradiance values"},
        {"field", m + "frame 0 foo=1 :" + zeros + "\n", "bad.frames:2: unknown field 'foo'"},
        {"twice", m + "frame 0 type=1 type=2 :" + zeros + "\n", "bad.frames:2: field 'type' given twice"},
        {"unit", m + "frame 0 sun=0.1,0.2,0.3 :" + zeros + "\n", "bad.frames:2: sun: (0.1, 0.2, 0.3) is not a unit vector"},
        {"sun count", m + "frame 0 sun=0,1 :" + zeros + "\n", "bad.frames:2: sun: expected 3 numbers, found 2"},
        {"type", m + "frame 0 type=7 :" + zeros + "\n", "bad.frames:2: type: '7' is not an image type 0-4"},
        {"glint", m + "frame 0 glint=-1,0,0,1 :" + zeros + "\n", "bad.frames:2: glint: negative intensity"},
        {"late header", m + "frame 0 :" + zeros + "\n@seed 3\n", "bad.frames:3: header line after the first frame"},
        {"dup header", m + "@seed 1\n@seed 2\n", "bad.frames:3: header key '@seed' given twice"},
        {"seed", m + "@seed -4\n", "bad.frames:2: @seed: '-4' is not an unsigned integer"},
        {"truncated", m + "@frames 2\nframe 0 :" + zeros + "\n", "bad.frames:2: @frames declares 2 frames but the file has 1"},
        {"sensor", m + "@sensor h=0.004 foo=2\n", "bad.frames:2: @sensor: unknown sensor parameter 'foo'"},
        {"profile", m + "@profile slit_width=abc\n", "bad.frames:2: @profile: slit_width: 'abc' is not a number"},
        {"garbage", m + "hello world\n", "bad.frames:2: expected a 'frame' record or an '@key value' header line, found 'hello world'"},
        {"no frames", m + "@seed 1\n", "bad.frames:2: no frames"},
        // Limits (docs/RELIABILITY.md; fuzz-repro frames_huge_irradiance_reads_black.frames).
        {"bright", m + "frame 0 :" + zeros.substr(0, 510) + " 1e305\n",
         "bad.frames:2: pixel 255: irradiance 1e+305 is above the limit of 1e+06"},
        {"declared many", m + "@frames 1000000\n", "bad.frames:2: @frames 1000000 is more than the limit of 20000 frames"},
    };
    for (const BadCase& c : cases) {
        try {
            (void)parse_frames(c.text, "bad.frames");
            ADD_FAILURE() << c.what << ": accepted";
        } catch (const FrameFileError& e) {
            EXPECT_NE(std::string(e.what()).find(c.expect), std::string::npos) << c.what << ": " << e.what();
        }
    }
    // One frame more than the limit, without a declared count: refused at that line.
    {
        std::string many = m;
        many.reserve((kMaxFileFrames + 1) * 40);
        for (size_t i = 0; i <= kMaxFileFrames; ++i) many += fmt::format("frame {} :{}\n", i, zeros);
        try {
            (void)parse_frames(many, "many.frames");
            ADD_FAILURE() << "accepted";
        } catch (const FrameFileError& e) {
            EXPECT_EQ(std::string(e.what()), fmt::format("many.frames:{}: more than 20000 frames (the limit)", kMaxFileFrames + 2));
        }
    }
    EXPECT_THROW(read_frames("/nonexistent/dir/x.frames"), FrameFileError);
    EXPECT_THROW(read_frames("/tmp"), FrameFileError);
    // A FrameFileError is an InputError: the command line reports it as bad input.
    EXPECT_THROW(read_frames("/nonexistent/dir/x.frames"), InputError);
}

TEST(Scene, StaticSceneRendersTheSunLinesAndGivesTruth) {
    const Optics o;
    const Vec3 sun = direction_deg(25, 60);
    Scene scene(o, sun);
    PixelIrradiance expect{};
    o.add_sun(sun, 1.0, expect);
    const PixelIrradiance& got = scene.irradiance(0.123);
    for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_EQ(got[k], expect[k]);
    EXPECT_EQ(scene.frame_index(5.0), 0u);
    ASSERT_TRUE(scene.truth(1.0));
    EXPECT_LT(angle_between_deg(from_truth(*scene.truth(1.0)), sun), 1e-12);
}

TEST(Scene, SweepStepsAlongTheGreatCircleInTime) {
    const Optics o;
    Scene scene = Scene::sweep(o, {0, 0, 1}, direction_deg(60, 0), 7, 0.1);
    EXPECT_EQ(scene.frame_index(-1.0), 0u);
    EXPECT_EQ(scene.frame_index(0.0999), 0u);
    EXPECT_EQ(scene.frame_index(0.25), 2u);
    EXPECT_EQ(scene.frame_index(99.0), 6u);
    EXPECT_LT(angle_between_deg(from_truth(*scene.truth(0.25)), direction_deg(20, 0)), 1e-9);
    EXPECT_LT(angle_between_deg(from_truth(*scene.truth(0.65)), direction_deg(60, 0)), 1e-9);
    const PixelIrradiance e = scene.irradiance(0.25);
    const PixelIrradiance expect = render_frame(o, scene.frames()[2]);
    EXPECT_EQ(e, expect);
    // The line moves with the sun: frame 6's x1 is far from frame 0's.
    EXPECT_GT(std::abs(o.lines(scene.frames()[6].sun)->x1() - o.lines(scene.frames()[0].sun)->x1()), 40.0);
}

TEST(Scene, GlintAndAlbedoAddToTheSun) {
    const Optics o;
    StrayLight stray;
    stray.glint = GlintSource{direction_deg(40, 200), 0.2};
    stray.albedo = AlbedoSource{direction_deg(100, 30), 0.3, 64.3};
    Scene scene(o, direction_deg(10, 10), stray);
    PixelIrradiance expect{};
    o.add_sun(direction_deg(10, 10), 1.0, expect);
    o.add_sun(direction_deg(40, 200), 0.2, expect);
    o.add_albedo(*stray.albedo, expect);
    const PixelIrradiance& got = scene.irradiance(0);
    for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_NEAR(got[k], expect[k], 1e-15);
}

TEST(Scene, FramePlaybackFollowsThePeriodThenHoldsOrLoops) {
    FramePlayback hold(sample_set(), 0.01);
    EXPECT_EQ(hold.frame_index(0.0), 0u);
    EXPECT_EQ(hold.frame_index(0.015), 1u);
    EXPECT_EQ(hold.frame_index(0.5), 2u);
    EXPECT_EQ(hold.irradiance(0.015)[0], sample_set().frames[1].e[0]);
    EXPECT_FALSE(hold.truth(0.015));  // frame 1 has no truth
    ASSERT_TRUE(hold.truth(0.025));
    FramePlayback loop(sample_set(), 0.01, true);
    EXPECT_EQ(loop.frame_index(0.035), 0u);
    EXPECT_EQ(loop.frame_index(0.045), 1u);
    EXPECT_THROW(FramePlayback(FrameSet{}, 0.01), std::invalid_argument);
}

TEST(FramesCommand, GenerateWritesAGridWithTruthAndHeader) {
    const std::string path = temp_path("grid.frames");
    ASSERT_EQ(run_cli({"frames", "generate", "--out", path, "--grid", "5", "--seed", "7"}), 0);
    const FrameSet s = read_frames(path);
    std::filesystem::remove(path);
    // A 5 x 5 grid at 35-degree steps: 13 of its points lie within the 70-degree cone.
    ASSERT_EQ(s.frames.size(), 13u);
    EXPECT_EQ(*s.meta_value("generator"), "iss8051 frames generate --grid 5 --fov 70 --seed 7 --slit-width 135");
    EXPECT_EQ(*s.meta_value("seed"), "7");
    EXPECT_EQ(*s.meta_value("noise"), "none");
    const Optics o(*s.sensor(), *s.profile());
    for (const FrameRecord& r : s.frames) {
        ASSERT_TRUE(r.sun && r.type && r.lines);
        EXPECT_LE(off_axis_deg(from_truth(*r.sun)), 70.0 + 1e-9);
        PixelIrradiance e{};
        o.add_sun(from_truth(*r.sun), 1.0, e);
        for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_NEAR(r.e[k], e[k], 5.000001e-6);
    }
    EXPECT_LT(off_axis_deg(from_truth(*s.frames[6].sun)), 1e-12);  // the grid's centre
}

TEST(FramesCommand, SameSeedSameFramesOtherSeedOtherFrames) {
    GenerateOptions a;
    a.random = 5;
    a.seed = 99;
    a.albedo = 0.3;
    a.glint = 0.1;
    a.noise = 0.001;
    a.perturb = 1.0;
    GenerateOptions b = a;
    b.seed = 100;
    EXPECT_EQ(format_frames(generate_frames(a)), format_frames(generate_frames(a)));
    EXPECT_NE(format_frames(generate_frames(a)), format_frames(generate_frames(b)));
    // Stray light is recorded and is what the irradiance holds (noise aside).
    a.noise = 0;
    const FrameSet s = generate_frames(a);
    const Optics o(*s.sensor(), *s.profile());
    EXPECT_NE(s.sensor()->to_string(), SensorParams{}.to_string());  // a perturbed unit
    for (const FrameRecord& r : s.frames) {
        ASSERT_TRUE(r.stray.albedo && r.stray.glint);
        const PixelIrradiance e = render_frame(o, SceneFrame{from_truth(*r.sun), r.stray, 0});
        for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_NEAR(r.e[k], e[k], 1e-12);
        EXPECT_GT(angle_between_deg(r.stray.albedo->direction, from_truth(*r.sun)), 64.3);
    }
}

TEST(FramesCommand, OverlapFramesHaveTheirTypes) {
    GenerateOptions g;
    g.overlap = 6;
    g.fov_deg = 60;
    const FrameSet s = generate_frames(g);
    ASSERT_EQ(s.frames.size(), 24u);
    for (size_t i = 0; i < s.frames.size(); ++i) {
        EXPECT_EQ(*s.frames[i].type, static_cast<int>(1 + i / 6));
        EXPECT_LE(off_axis_deg(from_truth(*s.frames[i].sun)), 60.0);
    }
}

TEST(FramesCommand, BadOptionsAreBadInput) {
    const std::string path = temp_path("never.frames");
    EXPECT_EQ(run_cli({"frames", "generate", "--out", path}), 2);  // nothing to generate
    EXPECT_EQ(run_cli({"frames", "generate", "--out", path, "--random", "3", "--fov", "95"}), 2);
    EXPECT_EQ(run_cli({"frames", "generate", "--out", path, "--random", "3", "--slit-width", "-5"}), 2);
    EXPECT_EQ(run_cli({"frames", "generate", "--random", "3"}), 2);  // --out is required
    EXPECT_FALSE(std::filesystem::exists(path));
    EXPECT_EQ(run_cli({"frames", "info", "/nonexistent/x.frames"}), 2);
}

TEST(FramesCommand, InfoSummarisesAFile) {
    GenerateOptions g;
    g.random = 4;
    g.overlap = 1;
    const std::string s = frames_summary(generate_frames(g), "x.frames");
    EXPECT_NE(s.find("x.frames: 8 frames"), std::string::npos) << s;
    EXPECT_NE(s.find("1 (A-C): 1"), std::string::npos) << s;
    EXPECT_NE(s.find("truth in 8 frames"), std::string::npos) << s;
}

// The committed regression set: 800 frames over the whole field, every Table 2 type.
const std::string kRegressionSet = std::string(ISS_SOURCE_DIR) + "/traces/regression_800.frames";

TEST(RegressionSet, CoversTheFieldAndEveryImageType) {
    const FrameSet s = read_frames(kRegressionSet);
    ASSERT_EQ(s.frames.size(), 800u);
    ASSERT_TRUE(s.meta_value("generator") && s.meta_value("seed"));
    const Optics o(*s.sensor(), *s.profile());
    std::array<int, 5> types{};
    double max_off = 0, x_lo = 0, x_hi = 0, y_lo = 0, y_hi = 0;
    for (const FrameRecord& r : s.frames) {
        ASSERT_TRUE(r.sun && r.type && r.lines);
        const Vec3 sun = from_truth(*r.sun);
        // The recorded truth is consistent with the header's optics.
        const auto l = o.lines(sun);
        for (int k = 0; k < 4; ++k) ASSERT_NEAR(l->p[k], (*r.lines)[k], 1e-5);
        ASSERT_EQ(o.image_type(*l), *r.type);
        ++types[*r.type];
        max_off = std::max(max_off, off_axis_deg(sun));
        const double ax = std::atan2(sun.x, sun.z) / kDegToRad, ay = std::atan2(sun.y, sun.z) / kDegToRad;
        x_lo = std::min(x_lo, ax);
        x_hi = std::max(x_hi, ax);
        y_lo = std::min(y_lo, ay);
        y_hi = std::max(y_hi, ay);
    }
    EXPECT_GE(types[0], 300);
    for (int t = 1; t <= 4; ++t) EXPECT_GE(types[t], 40) << "type " << t;
    EXPECT_LE(max_off, 70.0 + 1e-9);
    EXPECT_GT(max_off, 68.0);
    EXPECT_LT(x_lo, -60.0);
    EXPECT_GT(x_hi, 60.0);
    EXPECT_LT(y_lo, -60.0);
    EXPECT_GT(y_hi, 60.0);
}

TEST(RegressionSet, RegeneratesFromItsHeader) {
    const FrameSet s = read_frames(kRegressionSet);
    std::istringstream cmd(*s.meta_value("generator"));
    std::vector<std::string> args;
    std::string tok;
    while (cmd >> tok) args.push_back(tok);
    ASSERT_GE(args.size(), 3u);
    ASSERT_EQ(args[0], "iss8051");
    args.erase(args.begin());
    const std::string path = temp_path("regen.frames");
    args.push_back("--out");
    args.push_back(path);
    ASSERT_EQ(run_cli(args), 0);
    const FrameSet again = read_frames(path);
    std::filesystem::remove(path);
    ASSERT_EQ(again.frames.size(), s.frames.size());
    for (size_t i = 0; i < s.frames.size(); ++i) {
        ASSERT_LT(angle_between_deg(from_truth(*again.frames[i].sun), from_truth(*s.frames[i].sun)), 1e-9) << i;
        for (unsigned k = 0; k < kDetectorPixels; ++k) ASSERT_NEAR(again.frames[i].e[k], s.frames[i].e[k], 1.5e-5) << i;
    }
}

// The generator writes only what the reader takes (kMaxFileFrames per file): a larger set
// is refused before any frame is made, naming the limit.
TEST(FrameGenerator, RefusesMoreFramesThanAFileHolds) {
    GenerateOptions g;
    g.random = static_cast<unsigned>(kMaxFileFrames) + 1;
    try {
        generate_frames(g);
        FAIL() << "accepted " << g.random << " frames";
    } catch (const std::invalid_argument& e) {
        EXPECT_EQ(std::string(e.what()), "--random and --overlap: at most 20000 frames in one file (the frame file limit)");
    }
    g.random = 0;
    g.grid = 1000;  // 1000 x 1000 grid points: about 785,000 inside the field
    g.fov_deg = 89.9;
    try {
        generate_frames(g);
        FAIL() << "accepted the 1000 x 1000 grid";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("a frame file holds at most 20000 (split the set)"), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace iss::test
