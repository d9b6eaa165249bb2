// cml: control model learning from the command line.
#include <exception>
#include <iostream>

#include "cml/error.h"
#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{"cml: learn sparse forward models of a robot's dynamics and control with them"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "cml 0.1.0");
  cml::cli::AddFitCommand(app);
  cml::cli::AddPathCommand(app);
  cml::cli::AddInspectCommand(app);
  cml::cli::AddPredictCommand(app);
#ifdef CML_WITH_SIM
  cml::cli::AddExploreCommand(app);
  cml::cli::AddRampCommand(app);
  cml::cli::AddReproduceCommand(app);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11 prints the message; its own codes (100 and up) become 2, --help stays 0.
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const cml::Error& e) {
    std::cerr << "cml: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "cml: internal error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
