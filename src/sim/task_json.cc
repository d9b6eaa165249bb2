#include "task_json.h"

#include <cmath>
#include <string>

namespace cml::sim {
namespace {

using Json = nlohmann::ordered_json;

Json Number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

}  // namespace

Json TaskRunJson(const TaskResult& run) {
  Json metrics = Json::object();
  for (const MetricResult& m : run.metrics) {
    metrics[m.name] = {{"final_error", Number(m.final_error)},
                       {"max_error", Number(m.max_error)},
                       {"settle_time_s", Number(m.settle_time_s)},
                       {"success", m.success}};
  }
  Json steps = Json::object();
  for (const auto& [status, count] : run.episode.metrics.controller_status_steps) {
    steps[ToString(status)] = count;
  }
  return {{"success", run.success},
          {"final_error", Number(run.final_error)},
          {"settle_time_s", Number(run.settle_time_s)},
          {"fell", run.fell},
          {"status", std::string(StatusName(run.episode.metrics.status))},
          {"metrics", metrics},
          {"controller_status_steps", steps}};
}

}  // namespace cml::sim
