// cml plant: what a plant file defines, checked (plant_tools.h); --init prints a starter plant
// file for any MJCF.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "cli_util.h"
#include "cml/sim/paper_plant.h"
#include "cml/sim/plant.h"
#include "cml/sim/plant_tools.h"
#include "commands.h"
#include "sim_commands.h"

namespace cml::cli {
namespace {

struct PlantCommandOptions {
  std::string positional, plant, init;
  bool quiet = false;
};

void RunPlant(const PlantCommandOptions& o) {
  if (!o.init.empty()) {
    // The file on stdout, what to edit on stderr.
    const sim::StarterPlant starter = sim::MakeStarterPlant(o.init);
    std::fputs(starter.json.c_str(), stdout);
    if (o.quiet) return;
    for (const std::string& note : starter.notes) std::cerr << "cml plant: note: " << note << "\n";
    return;
  }
  const std::string& file = o.plant.empty() ? o.positional : o.plant;
  const sim::Plant plant(sim::ReadPlantFileOrPaper(file));
  const std::string description = sim::DescribePlant(plant);
  if (o.quiet) return;
  std::fputs(description.c_str(), stdout);
  std::printf("\nok: %s loads (%s, %s, %s)\n", plant.source().c_str(),
              Plural(static_cast<long>(plant.state_names().size()), "state").c_str(),
              Plural(static_cast<long>(plant.action_names().size()), "action").c_str(),
              Plural(static_cast<long>(plant.inner_loop().size()), "inner-loop variant").c_str());
}

}  // namespace

void AddPlantCommand(CLI::App& app) {
  auto o = std::make_shared<PlantCommandOptions>();
  CLI::App* cmd = app.add_subcommand("plant", std::string(SimCommandDescription("plant")));
  CLI::Option* positional =
      cmd->add_option("file", o->positional,
                      "Plant file to describe and check (or --plant); default: the paper's "
                      "robot, built in (plants/ubot5.json)");
  CLI::Option* plant = cmd->add_option("--plant", o->plant, "Plant file to describe and check")
                           ->excludes(positional);
  cmd->add_option("--init", o->init,
                  "Print a starter plant file for this MJCF model instead: every joint, site, "
                  "body, moving geom, sensor and actuator, to keep or delete")
      ->excludes(positional)
      ->excludes(plant);
  cmd->add_flag("--quiet,-q", o->quiet,
                "Print nothing but the starter file; only check a plant file (exit 0 when it "
                "loads)");
  cmd->callback([o] { RunPlant(*o); });
}

}  // namespace cml::cli
