// A tiny study of the whole-body uBot for the command tests: 30 s of exploration, a degree-1
// model over 11 states and 2 actions, two 1 s tasks (the second with two objective levels,
// a target and a push).
#pragma once

#include <string>

namespace cml::testing {

inline const std::string kWholeBodyPlant =
    std::string(CML_SOURCE_DIR) + "/plants/ubot5_wholebody.json";

inline const std::string kTinyStudy = R"({
  "format": "cml-study-spec", "version": 1, "name": "tiny",
  "plant": ")" + kWholeBodyPlant +
                                      R"(",
  "exploration": {"seconds": 30},
  "model": {"degree": 1,
            "state": ["pitch", "pitch_rate", "wheel_left_vel", "wheel_right_vel", "forward_speed",
                      "yaw_rate", "shoulder_pitch_left_pos", "shoulder_pitch_left_vel",
                      "hand_left_hz", "reach_left_x", "reach_left_y"],
            "action": ["shoulder_pitch_left_vel_ref", "forward_speed_ref"]},
  "controller": {"horizon": 5},
  "tasks": [
    {"name": "hold", "seconds": 1, "objective": "forward_speed=0",
     "metrics": [{"name": "speed", "error": "forward_speed=0", "tolerance": 0.05}]},
    {"name": "stack", "seconds": 1, "targets": {"reach": [0.9, 0.2, 0.55]},
     "objective": "forward_speed=0;reach_left_x=0,reach_left_y=0",
     "pushes": [{"body": "trunk", "force_n": [10, 0, 0], "start_s": 0.2, "duration_s": 0.1}],
     "metrics": [{"name": "position", "error": "base_x=0,base_y=0", "tolerance": 0.05, "require": "always"},
                 {"name": "hand", "error": "reach_left_x=0,reach_left_y=0", "tolerance": 1.0}]}
  ]
})";

}  // namespace cml::testing
