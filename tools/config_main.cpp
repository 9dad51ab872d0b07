// tandem_config: the configuration reference and the effective configuration of a profile.
//   describe [SECTION]          every key: type, unit, default, range, meaning (docs/config.md)
//   show PROFILE [--set k=v]    the profile as the services read it, every default filled in
//   defaults [NAME]             cell_nodes, backup_nodes, bus_url (cell_defaults.hpp), for the scripts
#include "node_registry.hpp"

#include <tandem/cli.hpp>
#include <tandem/config.hpp>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"tandem configuration: the reference of every key, and a profile's effective values"};
  app.require_subcommand(1);
  std::string section;
  CLI::App* describe = app.add_subcommand("describe", "every key with type, unit, default, range and meaning");
  describe->add_option("SECTION", section, "only this top-level section (bus, cell, ekf, ...)");
  std::string profile;
  std::vector<std::string> sets;
  CLI::App* show = app.add_subcommand("show", "a profile's effective configuration (defaults filled in)");
  show->add_option("PROFILE", profile, "profile YAML")->required();
  show->add_option("--set", sets, "override a key: section.key=value (repeatable)");
  std::string name;
  CLI::App* defaults = app.add_subcommand("defaults", "the service lists and the default bus URL (for scripts)");
  defaults->add_option("NAME", name, "only this one: cell_nodes, backup_nodes or bus_url");
  tandem::cli::parse(app, argc, argv);

  if (defaults->parsed()) {
    const std::pair<const char*, const char*> values[] = {{"cell_nodes", tandem::kCellNodes},
                                                          {"backup_nodes", tandem::kBackupNodes},
                                                          {"bus_url", tandem::kDefaultBusUrl}};
    for (const auto& [key, value] : values) {
      if (name.empty()) std::cout << key << " " << value << "\n";
      if (name == key) std::cout << value << "\n";
    }
    if (name.empty() ||
        std::any_of(std::begin(values), std::end(values), [&](const auto& v) { return name == v.first; }))
      return 0;
    std::cerr << "tandem_config defaults: unknown name '" << name << "' (cell_nodes, backup_nodes, bus_url)\n";
    return tandem::cli::kUsageExit;
  }

  if (describe->parsed()) {
    const auto& known = tandem::profile_sections();
    if (!section.empty() && std::find(known.begin(), known.end(), section) == known.end()) {
      std::string list;
      for (const auto& s : known) list += (list.empty() ? "" : ", ") + s;
      std::cerr << "tandem_config describe: unknown section '" << section << "' (known: " << list << ")\n";
      return tandem::cli::kUsageExit;
    }
    try {
      const auto rows = tandem::profile_schema();
      // a key without a meaning or unit is not documented: refuse to print a reference with holes
      const auto problems = tandem::schema_problems(rows);
      for (const auto& p : problems) std::cerr << "tandem_config describe: undocumented key " << p << "\n";
      if (!problems.empty()) return 1;
      std::cout << (section.empty() ? tandem::config_reference() : tandem::schema_markdown(rows, section));
    } catch (const std::exception& e) {
      std::cerr << "tandem_config describe: " << e.what() << "\n";
      return 1;
    }
    return 0;
  }
  try {
    const tandem::Config c = tandem::check_profile(profile, sets);
    YAML::Emitter out;
    out << c.effective();
    std::cout << "# " << profile << " as the services read it (every default filled in)\n" << out.c_str() << "\n";
  } catch (const tandem::ConfigError& e) {
    std::cerr << "tandem_config show: config error: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  } catch (const std::exception& e) {
    std::cerr << "tandem_config show: " << e.what() << "\n";
    return tandem::cli::kUsageExit;
  }
  return 0;
}
