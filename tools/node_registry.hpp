#pragma once
// Every service node that offline tools (replay, simulated time) can host in-process.
#include <tandem/cell_defaults.hpp>
#include <tandem/node.hpp>

#include <string>
#include <vector>

namespace tandem {

const std::vector<NodeSpec>& all_node_specs();
// Throws std::invalid_argument naming the known nodes if `name` is not one.
const NodeSpec& node_spec(const std::string& name);
// "a,b,c" -> specs, in the given order.
std::vector<NodeSpec> node_specs(const std::string& comma_list);

// Loads a profile and builds the named nodes from it, as the services do at start-up: throws
// ConfigError on an unknown, missing, mistyped or out-of-range key. Sections of other nodes are
// left unread (not typos). The returned Config holds the effective values (effective()).
Config check_profile(const std::string& path, const std::vector<std::string>& overrides,
                     const std::string& nodes = kCellNodes);
// Every key of every section, from the parse functions run on Config::describe(): what
// `tandem config describe` and docs/config.md show.
std::vector<KeyInfo> profile_schema();
// docs/config.md: a heading, then schema_markdown of profile_schema().
std::string config_reference();

}  // namespace tandem
