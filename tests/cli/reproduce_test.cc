// cml reproduce end to end, shortened (60 s exploration, 20 s ramp): the files, the
// summary's fields and the three behaviours; the refusals that write nothing, and a failure
// part way that leaves the earlier results intact.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace {

namespace fs = std::filesystem;

int RunCml(const std::string& args) {
  const std::string command = std::string(CML_BINARY) + " " + args + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string ReadText(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Runs cml and returns its exit code, with what it printed on stderr in *err and, when
// given, on stdout in *out.
int RunCml(const std::string& args, std::string* err, std::string* out = nullptr) {
  const std::string stem =
      (fs::temp_directory_path() / "cml_").string() + std::to_string(::getpid());
  const std::string command =
      std::string(CML_BINARY) + " " + args + " >" + stem + ".out 2>" + stem + ".err";
  const int status = std::system(command.c_str());
  *err = ReadText(stem + ".err");
  if (out) *out = ReadText(stem + ".out");
  fs::remove(stem + ".err");
  fs::remove(stem + ".out");
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A short exploration log and a degree-1 model of it that the ramp accepts, in folder.
void ExploreAndFit(const fs::path& folder, const fs::path& model) {
  ASSERT_EQ(RunCml("explore --seconds 4 -q --out " + (folder / "log.csv").string()), 0);
  ASSERT_EQ(RunCml("fit --data " + (folder / "log.csv").string() +
                   " --state pitch,pitch_rate,wheel_left_vel,wheel_right_vel --action "
                   "shoulder_left_vel_ref,shoulder_right_vel_ref --degree 1 -q --out " +
                   model.string()),
            0);
}

fs::path TempFolder(const std::string& name) {
  fs::path folder =
      fs::temp_directory_path() / ("cml_reproduce_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(folder);
  return folder;
}

TEST(ReproduceTest, ShortRunWritesTheSummaryAndShowsTheThreeBehaviours) {
  const fs::path out = TempFolder("short");
  ASSERT_EQ(
      RunCml("reproduce --out " + out.string() + " --explore-seconds 60 --ramp-seconds 20 -q"), 0);
  for (const char* name :
       {"summary.json", "summary.md", "log.csv", "model.json", "control_model.json", "ramp.json",
        "default_lqr.csv", "learned_arms.csv", "position_lqr.csv"}) {
    EXPECT_TRUE(fs::exists(out / name)) << name;
  }
  std::ifstream in(out / "summary.json");
  const nlohmann::json s = nlohmann::json::parse(in);
  // The command as given, flags by name only.
  EXPECT_EQ(s["command"], "cml reproduce --out " + out.string() +
                              " --explore-seconds 60 --ramp-seconds 20 --quiet");
  EXPECT_EQ(s["exploration"]["seconds"], 60.0);
  EXPECT_EQ(s["exploration"]["rate_hz"], 25.0);
  EXPECT_EQ(s["exploration"]["samples"], 1500);
  // The paper's model: 10 states after dropping the constant ones, 2 actions, 90 features.
  EXPECT_EQ(s["model"]["state"].size(), 10u);
  EXPECT_EQ(s["model"]["action"].size(), 2u);
  EXPECT_EQ(s["model"]["features"], 90);
  EXPECT_GT(s["model"]["selected"]["wheel_left_vel"].get<int>(), 0);
  EXPECT_LE(s["model"]["selected"]["wheel_left_vel"].get<int>(), 90);
  const auto& c = s["ramp"]["conditions"];
  EXPECT_EQ(s["ramp"]["slope_deg"], 10.0);
  // Default LQR: rolling on, not fallen.
  EXPECT_FALSE(c["default_lqr"]["fell"].get<bool>());
  EXPECT_TRUE(c["default_lqr"]["settle_time_s"].is_null());
  EXPECT_GT(c["default_lqr"]["final_speed_mps"].get<double>(), 0.1);
  // Learned arms: settled below 1 cm/s after a bounded roll.
  EXPECT_FALSE(c["learned_arms"]["fell"].get<bool>());
  EXPECT_TRUE(c["learned_arms"]["settle_time_s"].is_number());
  EXPECT_LT(c["learned_arms"]["final_speed_mps"].get<double>(), 0.01);
  EXPECT_GT(c["learned_arms"]["rolled_m"].get<double>(), 0.05);
  EXPECT_LT(c["learned_arms"]["rolled_m"].get<double>(), 0.6);
  // Position LQR: within a few centimetres.
  EXPECT_LT(std::abs(c["position_lqr"]["rolled_m"].get<double>()), 0.03);
  // A second run into the same folder is refused without --force, accepted with it.
  EXPECT_EQ(
      RunCml("reproduce --out " + out.string() + " --explore-seconds 60 --ramp-seconds 20 -q"), 1);
  // Given with a trailing slash, the folder is named once: "wrote DIR/: ...".
  std::string err, printed;
  EXPECT_EQ(
      RunCml("reproduce --out " + out.string() + "/ --explore-seconds 60 --ramp-seconds 20 --force",
             &err, &printed),
      0)
      << err;
  EXPECT_NE(printed.find("\nwrote " + out.string() + "/: summary.md"), std::string::npos)
      << printed;
  EXPECT_EQ(printed.find("//"), std::string::npos) << printed;
  fs::remove_all(out);
}

// Every entry of a folder by name, with its bytes.
std::map<std::string, std::string> ReadFolder(const fs::path& folder) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::directory_iterator(folder)) {
    std::ifstream in(entry.path(), std::ios::binary);
    files[entry.path().filename().string()] =
        std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return files;
}

// A run that fails part way leaves the earlier results exactly as they were. The failure:
// a 100 KiB file size limit (as a full disk would), which the short log and the models
// pass and the 30 s ramp time series do not.
// The paths' stopping rule and the paper's models: on the study's own log (240 s, seed 1:
// 90 features, 10 outputs), the default (auto: whole paths below 256 features) is the whole
// paths' model; `capped` keeps the choice on the noisy outputs (wheel and shoulder
// velocities) and ends paths earlier, but on a nearly noiseless one (shoulder_right_pos)
// the path sheds features after the bound and finds a better knot: why auto keeps whole
// paths for small libraries (docs/learning.md, section 5).
TEST(ReproduceTest, PathStopRulesOnThePapersLog) {
  const fs::path out = TempFolder("path_stop");
  fs::create_directories(out);
  const std::string log = (out / "log.csv").string();
  ASSERT_EQ(RunCml("explore --seconds 240 --seed 1 --no-safety-filter -q --out " + log), 0);
  std::map<std::string, nlohmann::json> models;
  for (const char* rule : {"full", "auto", "capped"}) {
    const fs::path model = out / (std::string(rule) + ".json");
    ASSERT_EQ(RunCml("fit --data " + log +
                     " --state pitch,pitch_rate,wheel_left_pos,wheel_right_pos,wheel_left_vel,"
                     "wheel_right_vel,shoulder_left_pos,shoulder_right_pos,shoulder_left_vel,"
                     "shoulder_right_vel --action shoulder_left_vel_ref,shoulder_right_vel_ref "
                     "--criterion bic -q --path-stop " +
                     rule + " --out " + model.string()),
              0);
    std::ifstream in(model);
    models[rule] = nlohmann::json::parse(in);
  }
  EXPECT_EQ(models["auto"]["outputs"], models["full"]["outputs"]);
  const nlohmann::json& full = models["full"]["outputs"];
  const nlohmann::json& capped = models["capped"]["outputs"];
  ASSERT_EQ(capped.size(), full.size());
  for (size_t i = 0; i < full.size(); ++i) {
    const std::string target = full[i]["target"];
    if (target.ends_with("_vel")) {
      EXPECT_EQ(capped[i], full[i]) << target;
    }
  }
  fs::remove_all(out);
}

TEST(ReproduceTest, FailurePartWayLeavesTheEarlierResultsIntact) {
  const fs::path out = TempFolder("part_way");
  ASSERT_EQ(
      RunCml("reproduce --out " + out.string() + " --explore-seconds 60 --ramp-seconds 20 -q"), 0);
  const auto before = ReadFolder(out);
  rlimit saved{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  rlimit limited = saved;
  limited.rlim_cur = rlim_t{100} * 1024;
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);  // writes fail with EFBIG instead
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &limited), 0);
  const int code = RunCml("reproduce --out " + out.string() +
                          " --explore-seconds 10 --ramp-seconds 30 -q --force");
  ::setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_EQ(code, 1);
  // The same files with the same bytes, and no staging folder left behind.
  const auto after = ReadFolder(out);
  EXPECT_EQ(after.size(), before.size());
  EXPECT_TRUE(after == before);
  fs::remove_all(out);
}

TEST(ReproduceTest, BadInputFailsBeforeWritingAnything) {
  const fs::path out = TempFolder("bad");
  EXPECT_EQ(RunCml("reproduce --out " + out.string() + " --explore-seconds -5"), 1);
  EXPECT_EQ(RunCml("reproduce --out " + out.string() + " --ramp-seconds -1"), 1);
  EXPECT_EQ(RunCml("reproduce --out " + out.string() + " --objective wheel_vel=0"), 1);
  EXPECT_EQ(RunCml("reproduce --out " + (out / "missing" / "deeper").string()), 1);
  // Start poses the robot cannot start from: a shoulder outside its range, a pitch beyond 0.6.
  EXPECT_EQ(RunCml("reproduce --out " + out.string() + " --start-arms 9"), 1);
  EXPECT_EQ(RunCml("reproduce --out " + out.string() + " --start-pitch 0.7"), 1);
  EXPECT_FALSE(fs::exists(out));
}

TEST(RampCommandTest, RejectsModelsThatDoNotMatchTheRobotAndWritesNothing) {
  const fs::path work = TempFolder("ramp");
  fs::create_directories(work);
  // A model over variables the robot does not have (fit on a small planted log).
  {
    std::ofstream log(work / "log.csv");
    log << "x,u\n";
    for (int i = 0; i < 40; ++i) log << 0.1 * i << "," << (i % 3) << "\n";
  }
  ASSERT_EQ(RunCml("fit --data " + (work / "log.csv").string() + " --state x --action u --out " +
                   (work / "model.json").string()),
            0);
  std::string err;
  EXPECT_EQ(
      RunCml("ramp --model " + (work / "model.json").string() + " --out " + (work / "r").string(),
             &err),
      1);
  // The message names the file and what it lacks.
  EXPECT_NE(err.find((work / "model.json").string() +
                     ": model state variables not sensed by the robot: x"),
            std::string::npos)
      << err;
  EXPECT_EQ(RunCml("ramp --model " + (work / "missing.json").string() + " --out " +
                   (work / "r").string()),
            1);
  EXPECT_FALSE(fs::exists(work / "r"));
  fs::remove_all(work);
}

// cml ramp --set-at changes knobs during every condition's run, as cml run --set-at: ramp.json
// lists the changes; a time outside the run or an unknown knob is refused before anything is
// written.
TEST(RampCommandTest, SetAtChangesKnobsDuringTheRuns) {
  const fs::path work = TempFolder("ramp_set_at");
  fs::create_directories(work);
  ASSERT_EQ(RunCml("explore --seconds 4 -q --out " + (work / "log.csv").string()), 0);
  ASSERT_EQ(RunCml("fit --data " + (work / "log.csv").string() +
                   " --state pitch,pitch_rate,wheel_left_vel,wheel_right_vel --action "
                   "shoulder_left_vel_ref,shoulder_right_vel_ref --degree 1 -q --out " +
                   (work / "m.json").string()),
            0);
  const std::string ramp = "ramp -q --model " + (work / "m.json").string() + " --seconds 6 ";
  std::string err;
  ASSERT_EQ(RunCml(ramp + "--set-at 1:slope_deg=12 --out " + (work / "r").string(), &err), 0)
      << err;
  std::ifstream in(work / "r" / "ramp.json");
  const auto summary = nlohmann::json::parse(in);
  ASSERT_EQ(summary["changes"].size(), 1u);
  EXPECT_EQ(summary["changes"][0]["t_s"], 1.0);
  EXPECT_EQ(summary["changes"][0]["knob"], "slope_deg");
  EXPECT_EQ(summary["changes"][0]["value"], 12.0);
  // The steeper ramp from 1 s on carries the default LQR further down than 10 deg throughout.
  ASSERT_EQ(RunCml(ramp + "--out " + (work / "r0").string(), &err), 0) << err;
  std::ifstream in0(work / "r0" / "ramp.json");
  const auto unchanged = nlohmann::json::parse(in0);
  EXPECT_FALSE(unchanged.contains("changes"));
  EXPECT_GT(summary["conditions"]["default_lqr"]["rolled_m"].get<double>(),
            unchanged["conditions"]["default_lqr"]["rolled_m"].get<double>() + 0.1);
  EXPECT_EQ(RunCml(ramp + "--set-at 7:slope_deg=12 --out " + (work / "bad").string(), &err), 1);
  EXPECT_NE(err.find("--set-at '7:slope_deg=12': expected SECONDS:knob=value"), std::string::npos)
      << err;
  EXPECT_EQ(RunCml(ramp + "--set-at 1:icy=1 --out " + (work / "bad").string(), &err), 1);
  EXPECT_NE(err.find("--set-at[0]: unknown knob 'icy'"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(work / "bad"));
  fs::remove_all(work);
}

// --robot takes the MJCF from a file: the repository's copy gives the built-in robot's log
// byte for byte; a missing file is an error of every command before anything is written.
TEST(RobotFlagTest, ExploreReadsTheMjcfFileAndRejectsAMissingOne) {
  const fs::path work = TempFolder("robot_flag");
  fs::create_directories(work);
  const std::string robot = std::string(CML_SOURCE_DIR) + "/models/ubot5.xml";
  ASSERT_EQ(RunCml("explore --seconds 4 -q --out " + (work / "builtin.csv").string()), 0);
  ASSERT_EQ(
      RunCml("explore --seconds 4 -q --robot " + robot + " --out " + (work / "file.csv").string()),
      0);
  const auto files = ReadFolder(work);
  EXPECT_EQ(files.at("builtin.csv"), files.at("file.csv"));
  const std::string missing = (work / "missing.xml").string();
  EXPECT_EQ(
      RunCml("explore --seconds 4 -q --robot " + missing + " --out " + (work / "x.csv").string()),
      1);
  EXPECT_EQ(RunCml("reproduce -q --robot " + missing + " --out " + (work / "r").string()), 1);
  EXPECT_EQ(RunCml("fit --data " + (work / "file.csv").string() +
                   " --state pitch,pitch_rate,wheel_left_vel,wheel_right_vel --action "
                   "shoulder_left_vel_ref,shoulder_right_vel_ref --degree 1 -q --out " +
                   (work / "m.json").string()),
            0);
  EXPECT_EQ(RunCml("ramp -q --model " + (work / "m.json").string() + " --robot " + missing +
                   " --out " + (work / "r").string()),
            1);
  EXPECT_FALSE(fs::exists(work / "x.csv"));
  EXPECT_FALSE(fs::exists(work / "r"));
  fs::remove_all(work);
}

// Errors of the options name the flags the user typed, not the library's fields.
TEST(RampCommandTest, OptionErrorsNameTheFlags) {
  std::string err;
  EXPECT_EQ(RunCml("ramp --model m.json --out r --seconds 5", &err), 1);
  EXPECT_EQ(err.rfind("cml: error: --seconds: expected a duration longer than the final window", 0),
            0u)
      << err;
  EXPECT_EQ(RunCml("reproduce --out r --ramp-seconds 5", &err), 1);
  EXPECT_EQ(err.rfind("cml: error: --ramp-seconds: ", 0), 0u) << err;
  EXPECT_EQ(RunCml("reproduce --out r --explore-seconds -5", &err), 1);
  EXPECT_EQ(err.rfind("cml: error: --explore-seconds: ", 0), 0u) << err;
  // A start the plant cannot start from is named by the flags that set it.
  EXPECT_EQ(RunCml("ramp --model m.json --out r --start-pitch 0.7", &err), 1);
  EXPECT_EQ(err.rfind("cml: error: --start-pitch, --start-arms: cannot start from root.pitch = "
                      "0.7, shoulder_left = 0, shoulder_right = 0 on the 10 deg slope: ",
                      0),
            0u)
      << err;
  EXPECT_NE(err.find("state 'pitch' = 0.7 outside its safe bounds [-0.6, 0.6]"), std::string::npos)
      << err;
  EXPECT_EQ(RunCml("explore --out x.csv --max-speed -1", &err), 1);
  EXPECT_EQ(err.rfind("cml: error: --max-speed: ", 0), 0u) << err;
  EXPECT_EQ(err.find("Options"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists("r") || fs::exists("x.csv"));
}

// An input inside the result folder, named like one of its results, is refused even with
// --force (it would be replaced), before anything runs; the input stays as it was.
TEST(RampCommandTest, AnInputAmongTheResultsIsRefusedEvenWithForce) {
  const fs::path work = TempFolder("input_in_out");
  fs::create_directories(work);
  ExploreAndFit(work, work / "ramp.json");
  const std::string model = ReadText(work / "ramp.json");
  std::string err;
  EXPECT_EQ(RunCml("ramp -q --force --seconds 11 --model " + (work / "ramp.json").string() +
                       " --out " + work.string(),
                   &err),
            1);
  EXPECT_NE(err.find("is the same file as the input"), std::string::npos) << err;
  EXPECT_EQ(ReadText(work / "ramp.json"), model);
  // reproduce with its robot's MJCF where the model would go.
  fs::copy_file(std::string(CML_SOURCE_DIR) + "/models/ubot5.xml", work / "model.json");
  const std::string robot = ReadText(work / "model.json");
  EXPECT_EQ(RunCml("reproduce -q --force --explore-seconds 10 --ramp-seconds 11 --robot " +
                       (work / "model.json").string() + " --out " + work.string(),
                   &err),
            1);
  EXPECT_NE(err.find("is the same file as the input"), std::string::npos) << err;
  EXPECT_EQ(ReadText(work / "model.json"), robot);
  EXPECT_FALSE(fs::exists(work / "summary.json"));
  fs::remove_all(work);
}

// --video is a switch: the video goes beside the log, log.csv giving log.mp4.
TEST(ExploreCommandTest, VideoIsASwitchWrittenBesideTheLog) {
  const fs::path work = TempFolder("video");
  fs::create_directories(work);
  std::string err;
  const int code =
      RunCml("explore --seconds 0.2 -q --video --out " + (work / "log.csv").string(), &err);
  if (code == 1 && err.find("without EGL") != std::string::npos) GTEST_SKIP() << err;
  EXPECT_EQ(code, 0) << err;
  EXPECT_TRUE(fs::exists(work / "log.csv"));
  EXPECT_GT(fs::file_size(work / "log.mp4"), 0u);
  fs::remove_all(work);
}

}  // namespace
