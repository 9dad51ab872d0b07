#pragma once
// The main() of every service executable: parse the command line, load and check the config
// section, open the bus, run the node until SIGINT/SIGTERM.
#include <tandem/node.hpp>

namespace tandem {

int service_main(int argc, char** argv, const NodeSpec& spec);

// The LCM URL of a profile's `bus` section.
std::string bus_url(const Config& profile);

}  // namespace tandem
