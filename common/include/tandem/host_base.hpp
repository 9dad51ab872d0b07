#pragma once
// What the live host and the loop host share: the hosted nodes with their contexts, one start-up
// and heartbeat rule (each node started in turn, then its STATUS every second from then on, the
// watchdog applied by report()), and one way a node's callback fails (NodeContext::guarded).
#include <tandem/node.hpp>

#include <memory>
#include <string>
#include <vector>

namespace tandem {

class HostBase {
 public:
  virtual ~HostBase();
  HostBase(const HostBase&) = delete;
  HostBase& operator=(const HostBase&) = delete;

 protected:
  HostBase() = default;
  void add(std::unique_ptr<NodeContext> ctx, std::unique_ptr<Node> node);
  // Starts the nodes in the order added, each followed by its 1 Hz heartbeat.
  void start_nodes();
  const std::vector<std::unique_ptr<NodeContext>>& contexts() const { return contexts_; }

 private:
  std::vector<std::unique_ptr<NodeContext>> contexts_;
  std::vector<std::unique_ptr<Node>> nodes_;
};

// A profile file with the --set overrides applied and its top level checked (no unknown section).
Config load_profile(const std::string& path, const std::vector<std::string>& overrides);
// The node of `spec` from its section of `profile`, every key of the section read and checked:
// how services, check-config and the offline tools all build a node. Throws ConfigError.
std::unique_ptr<Node> make_node(const NodeSpec& spec, const Config& profile);

}  // namespace tandem
