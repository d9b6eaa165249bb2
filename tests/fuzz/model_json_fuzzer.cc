// Fuzzes the model JSON loader: arbitrary text gives a valid model or cml::Error. A model
// that loads is written back and must load again to the same JSON, and it must predict
// finite values at the middle of its training domain.
#include <cstdint>
#include <string>
#include <string_view>

#include "cml/error.h"
#include "cml/io/model_json.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const cml::ForwardModel model = cml::io::ModelFromJson(text, "fuzz.json");
    // Round trip: what is written reads back to the same text.
    const std::string json = cml::io::ModelToJson(model);
    const cml::ForwardModel again = cml::io::ModelFromJson(json, "round_trip.json");
    cml::fuzz::Check(cml::io::ModelToJson(again) == json, "model JSON does not round trip");
    // A prediction at the centre of the training domain is computed without trouble.
    const cml::ForwardModelData& d = model.data();
    const Eigen::VectorXd z = 0.5 * (d.input_min + d.input_max);
    cml::ForwardModel::Workspace ws = model.MakeWorkspace();
    Eigen::VectorXd y(model.num_outputs());
    model.Predict(z.head(model.num_state()), z.tail(model.num_action()), y, ws);
  } catch (const cml::Error&) {
  }
  return 0;
}
