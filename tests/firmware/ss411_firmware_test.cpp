// The SS-411 firmware image on the simulated board: NSP commands and their replies, bad
// input counted and survived, patches checked by CRC, the paper's timing targets.
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "app/runner.h"
#include "../../firmware/algo/peak_model_coeffs.h"

namespace iss {
namespace {

const std::string kImage = std::string(ISS_BINARY_DIR) + "/firmware/asm/ss411_asm.ihx";

std::string write_script(const std::string& name, const std::string& text) {
    const std::string path = std::string(ISS_BINARY_DIR) + "/" + name;
    std::ofstream(path) << text;
    return path;
}

nlohmann::json run(const std::string& script, double seconds, bool profile = false,
                   int expected_exit = exit_status::kLimitReached) {
    RunConfig c;
    c.run.image = kImage;
    c.board.enabled = true;
    c.board.ss411.sun_theta_deg = 30;
    c.board.ss411.sun_azimuth_deg = 40;
    c.board.ss411.nsp_script_path = script;
    c.run.limits.max_cycles = Cycles{static_cast<uint64_t>(seconds * 49e6)};
    c.run.quiet = true;
    c.run.echo_simif = false;
    c.audit.profile = profile;
    c.audit.print_tables = false;
    const RunResult r = run_image(c);
    EXPECT_EQ(r.exit_code, expected_exit) << "runs until the cycle limit (or halts in idle)";
    return r.report;
}

// The replies (from_chip packets that answered a command), in order.
std::vector<nlohmann::json> replies(const nlohmann::json& report) {
    std::vector<nlohmann::json> out;
    for (const auto& p : report["packets"])
        if (p.value("dir", "") == "from_chip" && p.value("matched", false)) out.push_back(p);
    return out;
}

TEST(Ss411Firmware, AnswersPingTelemetryAndConfiguration) {
    const auto rep = run(write_script("fw_cmds.nsp", "at 20ms PING\n"
                                                     "at 30ms APP_COMMAND id=3 peak_pct=30 dip_pct=40\n"
                                                     "at 40ms APP_TELEMETRY id=1\n"
                                                     "at 50ms APP_COMMAND id=3 peak_pct=0 dip_pct=40\n"
                                                     "at 60ms CMD code=0x1F\n"
                                                     "at 70ms APP_TELEMETRY id=3\n"),
                         0.1);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 6u) << rep["packets"].dump(1);
    EXPECT_EQ(r[0]["command"], "PING");
    EXPECT_EQ(r[0]["ack"], true);
    EXPECT_EQ(r[0]["fields"]["id"], "SS-411 iss8051 firmware 1.0");
    EXPECT_EQ(r[1]["ack"], true);
    EXPECT_EQ(r[2]["fields"]["peak_pct"], 30);
    EXPECT_EQ(r[2]["fields"]["dip_pct"], 40);
    EXPECT_EQ(r[2]["fields"]["max_iter"], 10);
    EXPECT_EQ(r[2]["fields"]["from_flash"], 0) << "erased flash: defaults";
    EXPECT_EQ(r[3]["ack"], false) << "peak_pct 0 is out of range";
    EXPECT_EQ(r[3]["data"], "03");
    EXPECT_EQ(r[4]["ack"], false) << "unknown command";
    EXPECT_EQ(r[4]["data"], "01");
    EXPECT_NEAR(r[5]["fields"]["h"].get<double>(), 4.0e-3, 1e-9);
    EXPECT_NEAR(r[5]["fields"]["n_glass"].get<double>(), 1.51, 1e-6);
}

TEST(Ss411Firmware, BadFramesAreDroppedCountedAndSurvived) {
    const auto rep = run(write_script("fw_bad.nsp", "at 20ms RAW timeout=5ms 40 11 80 00 00\n"          // bad CRC
                                                    "at 30ms RAW timeout=5ms 40 11\n"                   // too short
                                                    "at 40ms RAW wire timeout=5ms C0 40 DB 00 11 C0\n"  // bad escape
                                                    "at 50ms RAW crc timeout=5ms 41 11 80\n"            // not for us
                                                    "at 60ms TELEMETRY\n"
                                                    "at 70ms PING\n"),
                         0.1);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 2u) << rep["packets"].dump(1);
    const auto& t = r[0]["fields"];
    EXPECT_EQ(t["bad_crc"], 1);
    EXPECT_EQ(t["too_short"], 1);
    EXPECT_EQ(t["rx_errors"], 1) << "the bad escape";
    EXPECT_EQ(t["not_for_us"], 1);
    EXPECT_EQ(r[1]["command"], "PING");
    EXPECT_EQ(r[1]["ack"], true) << "still answering";
    EXPECT_EQ(rep["resets"].size(), 0u) << rep["resets"].dump();
}

// The seam correction's constant (docs/ICD.md SENSOR): 0 by default, range-checked, read
// back as sent.
TEST(Ss411Firmware, SensorCarriesTheSeamOffset) {
    const std::string sensor = "APP_COMMAND id=6 h=0.004 rho_x=-0.0057 rho_y=-0.0057 psi=0.785398163 phi=0 n_glass=1.51 "
                               "pitch=6.35e-05 d_x=0.00075 d_y=0.00025 seam_px=";
    const auto rep = run(write_script("fw_seam.nsp", "at 20ms APP_TELEMETRY id=3\n"
                                                     "at 30ms " + sensor + "1.5\n"
                                                     "at 40ms " + sensor + "-0.125\n"
                                                     "at 50ms APP_TELEMETRY id=3\n"),
                         0.08);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 4u) << rep["packets"].dump(1);
    EXPECT_EQ(r[0]["fields"]["seam_px"].get<double>(), 0.0) << "defaults: no seam correction";
    EXPECT_EQ(r[1]["ack"], false) << "seam_px must be within +-1 px";
    EXPECT_EQ(r[1]["data"], "03");
    EXPECT_EQ(r[2]["ack"], true);
    EXPECT_EQ(r[3]["fields"]["seam_px"].get<double>(), -0.125);
}

// The unit's peak model (docs/ICD.md PEAK_MODEL): the generated constants by default,
// range-checked (c4 > 0, 0.5 <= umax <= 8 px), read back as sent, and in the
// configuration's CRC (SAVE_CONFIG, then a restart from flash: CONFIG from_flash).
TEST(Ss411Firmware, PeakModelIsAConfigurationItem) {
    const std::string set = "APP_COMMAND id=9 e=-0.3 c4=0.5 c5=-0.2 f=0.9 k=0.1 umax2=4 umax=";
    const auto rep = run(write_script("fw_peak.nsp", "at 20ms APP_TELEMETRY id=4\n"
                                                     "at 30ms " + set + "8.5 c1=0.05 c2=-0.3\n"
                                                     "at 40ms APP_COMMAND id=9 e=-0.3 c4=-0.5 c5=-0.2 f=0.9 k=0.1 umax2=4 umax=2 c1=0.05 c2=-0.3\n"
                                                     "at 50ms " + set + "8 c1=0.05 c2=-0.3\n"
                                                     "at 60ms APP_TELEMETRY id=4\n"
                                                     "at 70ms APP_COMMAND id=7\n"
                                                     "at 80ms APP_TELEMETRY id=4\n"),
                         0.1);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 7u) << rep["packets"].dump(1);
    const auto& d = r[0]["fields"];
    EXPECT_EQ(d["item"], "PEAK_MODEL");
    EXPECT_EQ(d["c1"].get<double>(), PEAK_C1);
    EXPECT_EQ(d["c2"].get<double>(), PEAK_C2);
    EXPECT_EQ(d["c4"].get<double>(), PEAK_C4);
    EXPECT_EQ(d["c5"].get<double>(), PEAK_C5);
    EXPECT_EQ(d["umax"].get<double>(), PEAK_UMAX);
    EXPECT_EQ(d["umax2"].get<double>(), PEAK_UMAX2);
    EXPECT_EQ(d["k"].get<double>(), static_cast<float>(PEAK_C1 / PEAK_C4)) << "K = c1 / c4";
    EXPECT_EQ(r[1]["ack"], false) << "umax above 8 px";
    EXPECT_EQ(r[1]["data"], "03");
    EXPECT_EQ(r[2]["ack"], false) << "c4 not positive";
    EXPECT_EQ(r[3]["ack"], true);
    const auto& s = r[4]["fields"];
    EXPECT_EQ(s["umax"].get<double>(), 8.0) << "8 px is the largest accepted";
    EXPECT_EQ(s["c4"].get<double>(), 0.5);
    EXPECT_EQ(s["e"].get<double>(), static_cast<float>(-0.3));
    EXPECT_EQ(r[5]["ack"], true) << "DEFAULTS";
    EXPECT_EQ(r[6]["fields"]["c4"].get<double>(), PEAK_C4) << "DEFAULTS restores the generated model";
}

TEST(Ss411Firmware, PatchIsCheckedByCrcAndReadBack) {
    const auto rep = run(write_script("fw_patch.nsp", "at 20ms PATCH addr=0x7400 data=0102C0DB05\n"
                                                      "at 60ms PEEK addr=0x7400 length=5\n"
                                                      "at 70ms CMD code=0x0B hex=00740102FFFF\n"   // wrong CRC
                                                      "at 80ms PATCH addr=0x0100 data=AA\n"),      // outside the area
                         0.12);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 4u) << rep["packets"].dump(1);
    EXPECT_EQ(r[0]["ack"], true);
    EXPECT_EQ(r[1]["fields"]["data"], "01 02 C0 DB 05");
    EXPECT_EQ(r[2]["ack"], false);
    EXPECT_EQ(r[2]["data"], "04") << "NACK: CRC";
    EXPECT_EQ(r[3]["ack"], false);
    EXPECT_EQ(r[3]["data"], "05") << "NACK: address";
}

TEST(Ss411Firmware, MeetsThePapersTimingAndReportsTheSun) {
    const auto rep = run(write_script("fw_time.nsp", "every 100ms SUN_VECTOR\n"), 0.45, true);
    const auto& stages = rep["stages"]["stages"];
    auto stage = [&](const std::string& name) {
        for (const auto& s : stages)
            if (s["name"] == name) return s;
        ADD_FAILURE() << "no stage " << name;
        return nlohmann::json{};
    };
    EXPECT_LT(stage("segmentation")["ms"]["max"].get<double>(), 5.0);
    EXPECT_LT(stage("nlsq_iteration")["ms"]["max"].get<double>(), 15.4);
    ASSERT_GE(stage("acquisition")["count"].get<int>(), 3);
    const auto& sv = rep["sun_vectors"];
    EXPECT_GE(sv["valid"].get<int>(), 3);
    EXPECT_LT(sv["error_deg"]["max"].get<double>(), 0.3);
    EXPECT_TRUE(rep["ram"]["stack_overflows"].empty() || rep["ram"]["stack_overflows"] == 0) << rep["ram"]["stack_overflows"].dump();
}

// In MODE 0 (measure on SYNC only) the firmware waits in PCON idle, not in a polling
// loop: the core executes no instruction between the UART interrupts, and every SYNC
// still gets its measurement. After the last reply nothing is left to wake it: the
// simulator ends the run as halted (in idle with no event to come).
TEST(Ss411Firmware, IdlesBetweenMeasurementsOnSync) {
    const auto rep = run(write_script("fw_idle.nsp", "at 5ms APP_COMMAND id=2 mode=0\n"
                                                     "at 100ms SYNC\n"
                                                     "at 190ms SUN_VECTOR\n"
                                                     "at 200ms SYNC\n"
                                                     "at 290ms SUN_VECTOR\n"),
                         0.4, true, exit_status::kHalted);
    const auto r = replies(rep);
    ASSERT_EQ(r.size(), 5u) << rep["packets"].dump(1);
    EXPECT_EQ(r[2]["fields"]["status"].get<int>() & 1, 1) << "a valid sun vector after the first SYNC";
    EXPECT_EQ(r[4]["fields"]["status"].get<int>() & 1, 1);
    EXPECT_EQ(r[4]["fields"]["frame"].get<int>(), r[2]["fields"]["frame"].get<int>() + 1) << "one acquisition per SYNC";
    uint64_t busy = 0;
    for (const auto& s : rep["stages"]["stages"])
        if (s["name"] == "measurement") busy = s["cycles"]["total"].get<uint64_t>();
    const uint64_t cycles = rep["cycles"].get<uint64_t>(), instructions = rep["instructions"].get<uint64_t>();
    // Busy only in the measurements (each instruction takes 2 clocks or more): the
    // instructions fit into the measurements' cycles, with no idle loop's on top.
    EXPECT_LT(instructions, busy / 2 + cycles / 100) << "cycles " << cycles << ", measurement cycles " << busy;
}

}  // namespace
}  // namespace iss
