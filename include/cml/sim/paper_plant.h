// The paper's robot as a plant, built in: plants/ubot5.json and models/ubot5.xml as they were
// when this library was built, so that the commands (without --plant) and the paper's ramp
// experiment work from any folder.
#pragma once

#include <string>

#include "cml/sim/plant_spec.h"

namespace cml::sim {

// The name the built-in plant goes by in messages and results.
inline constexpr const char* kPaperPlantSource = "plants/ubot5.json (built in)";

// The parsed plant file, its MJCF given as text (spec.model_xml).
PlantSpec PaperPlantSpec();

// The plant file at path, or the paper's plant when path is empty (the commands' --plant).
PlantSpec ReadPlantFileOrPaper(const std::string& path);

}  // namespace cml::sim
