// tandem_check_config: builds every named node from a profile, so a bad key stops `tandem up`
// before anything starts.
#include "node_registry.hpp"

#include <tandem/cli.hpp>
#include <tandem/config.hpp>

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Check a tandem profile for the named nodes"};
  std::string config, nodes = tandem::kCellNodes;
  app.add_option("--config", config, "profile YAML")->required();
  app.add_option("--nodes", nodes, "comma-separated nodes")->capture_default_str();
  tandem::cli::parse(app, argc, argv);
  try {
    tandem::check_profile(config, {}, nodes);
  } catch (const tandem::ConfigError& e) {
    std::cerr << "config error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
