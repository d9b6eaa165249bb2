// A task run as JSON, shared by cml study's summary.json and cml compare's compare.json
// (docs/file-formats.md): success, final error, settle time, fall, plant status, per metric
// its errors, settle time and success, and the controller's status counts.
#pragma once

#include <nlohmann/json.hpp>

#include "cml/sim/study.h"

namespace cml::sim {

nlohmann::ordered_json TaskRunJson(const TaskResult& run);

}  // namespace cml::sim
