#include "tandem/service_main.hpp"

#include <tandem/live_host.hpp>

#include <tandem/cli.hpp>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <atomic>
#include <csignal>
#include <iostream>

namespace tandem {

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

namespace {
bool is_lcm_url(const std::string& url) {
  for (const char* scheme : {"udpm://", "memq://", "file://", "udp://"})
    if (url.rfind(scheme, 0) == 0) return true;
  return false;
}
}  // namespace

std::string bus_url(const Config& profile) {
  Config bus = profile.section("bus");
  std::string url = bus.string("lcm_url", "LCM URL of the bus (udpm://group:port?ttl=0 keeps it on this host)");
  bus.check(is_lcm_url(url), "lcm_url", "must be an LCM URL (udpm://…)");
  bus.finish();
  return url;
}

int service_main(int argc, char** argv, const NodeSpec& spec) {
  CLI::App app{"tandem service " + spec.name};
  std::string config_path;
  std::string url_override;
  app.add_option("-c,--config", config_path, "profile YAML (deploy/profiles/*.yaml)")->required();
  std::vector<std::string> overrides;
  app.add_option("--lcm-url", url_override, "override the profile's bus.lcm_url");
  app.add_option("--set", overrides, "override a config key: section.key=value (repeatable)");
  tandem::cli::parse(app, argc, argv);
  if (!url_override.empty() && !is_lcm_url(url_override)) {
    std::cerr << spec.name << ": --lcm-url '" << url_override << "' is not an LCM URL (udpm://…)\n";
    return cli::kUsageExit;  // a usage error: supervisord does not restart on 2
  }

  std::unique_ptr<Node> node;
  std::string url;
  try {
    Config profile = load_profile(config_path, overrides);
    url = bus_url(profile);
    node = make_node(spec, profile);
  } catch (const ConfigError& e) {
    std::cerr << spec.name << ": config error: " << e.what() << "\n";
    return 2;
  }
  if (!url_override.empty()) url = url_override;

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    LiveHost host(url);
    host.add_node(spec.name, std::move(node));
    spdlog::info("{}: running on {}", spec.name, url);
    int rc = host.run(g_stop);
    spdlog::info("{}: stopped", spec.name);
    return rc;
  } catch (const std::exception& e) {
    std::cerr << spec.name << ": " << e.what() << "\n";
    return 1;
  }
}

}  // namespace tandem
