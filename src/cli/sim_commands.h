// The simulation commands (explore, run, plant, ramp, reproduce, study) are built into a helper
// program, cml-sim, so that the learning commands start without loading MuJoCo and OpenGL: `cml
// explore ...` runs `cml-sim explore ...` in its place. This table gives both programs the
// commands' names and one-line descriptions.
#pragma once

#include <string_view>

namespace cml::cli {

struct SimCommand {
  std::string_view name;
  std::string_view description;
};

inline constexpr SimCommand kSimCommands[] = {
    {"explore",
     "Simulate the robot balancing under the default LQR while its shoulders follow random "
     "velocity references (or any plant with --plant: random held actions); log every action "
     "step as CSV"},
    {"run",
     "Run a plant for a while under the controller through a learned model, to an objective; "
     "write its time series and metrics"},
    {"plant",
     "Describe and check a plant file (states, actions, actuators, inner-loop gains, knobs), or "
     "print a starter plant file for any MJCF model (--init)"},
    {"ramp",
     "Run the ramp experiment: default LQR, default LQR + learned arm controller, "
     "position-holding LQR, from the same start at the top of the ramp"},
    {"reproduce",
     "The paper's study end to end: explore, fit (degree 2, lasso + BIC), ramp experiment, "
     "summary and figures in one folder"},
    {"study",
     "A study of several tasks from one learned model per seed (studies/wholebody.json): "
     "explore, fit, every task, figures, videos, summary"},
    {"compare",
     "Compare model classes (lasso, least squares, linear, ridge, LWPR) on one log or a plant: "
     "held-out one-step and rollout nMSE, fit and call times, model size and, on the uBot, the "
     "ramp"},
};

// The description of a simulation command; "" for a name that is not one.
constexpr std::string_view SimCommandDescription(std::string_view name) {
  for (const SimCommand& command : kSimCommands) {
    if (command.name == name) return command.description;
  }
  return "";
}

}  // namespace cml::cli
