#include "cml/sim/paper_plant.h"

#include <string>

#include "builtin_model.h"

namespace cml::sim {

PlantSpec PaperPlantSpec() {
  PlantSpec spec = ParsePlantJson(BuiltinPlantJson(), kPaperPlantSource);
  spec.model_path = "models/ubot5.xml (built in)";
  spec.model_xml = std::string(BuiltinModelXml());
  return spec;
}

PlantSpec ReadPlantFileOrPaper(const std::string& path) {
  return path.empty() ? PaperPlantSpec() : ReadPlantFile(path);
}

}  // namespace cml::sim
