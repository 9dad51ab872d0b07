#include "tandem/host_base.hpp"

#include <tandem/channels.hpp>

namespace tandem {

HostBase::~HostBase() = default;

void HostBase::add(std::unique_ptr<NodeContext> ctx, std::unique_ptr<Node> node) {
  contexts_.push_back(std::move(ctx));
  nodes_.push_back(std::move(node));
}

void HostBase::start_nodes() {
  for (size_t i = 0; i < nodes_.size(); ++i) {
    NodeContext* ctx = contexts_[i].get();
    nodes_[i]->start(*ctx);
    ctx->every(kMicrosPerSecond, [ctx](Utime t) { ctx->publish(channel::kStatus, ctx->status().report(t)); });
  }
}

Config load_profile(const std::string& path, const std::vector<std::string>& overrides) {
  Config profile = Config::load_file(path, overrides);
  profile.refuse_unknown(profile_sections());
  return profile;
}

std::unique_ptr<Node> make_node(const NodeSpec& spec, const Config& profile) {
  Config section = profile.section(spec.name);
  auto node = spec.make(section, profile);
  section.finish();
  return node;
}

}  // namespace tandem
