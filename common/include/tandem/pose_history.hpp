#pragma once
// A short history of timed poses (e.g. the arm's end-effector from ARM_STATE), interpolated at
// any instant inside it: linear in position, slerp in orientation; held at the ends.
#include <tandem/input_checks.hpp>
#include <tandem/time.hpp>

#include <Eigen/Geometry>

#include <deque>
#include <optional>

namespace tandem {

class PoseHistory;
// Adds a timed pose to `h` through `gate`; a re-anchored stream starts the history anew.
bool push_checked(PoseHistory& h, UtimeGate& gate, Utime t, const Eigen::Isometry3d& T, Utime now,
                  StatusCounters& status);

class PoseHistory {
 public:
  explicit PoseHistory(double keep_s = 2.0) : keep_(from_seconds(keep_s)) {}
  // False (nothing kept) if utime does not increase.
  bool push(Utime t, const Eigen::Isometry3d& T);
  std::optional<Eigen::Isometry3d> at(Utime t) const;
  bool empty() const { return poses_.empty(); }
  void clear() { poses_.clear(); }
  // utime of the newest pose (0 if none).
  Utime newest() const { return poses_.empty() ? 0 : poses_.back().first; }

 private:
  Utime keep_;
  std::deque<std::pair<Utime, Eigen::Isometry3d>> poses_;
};

inline bool PoseHistory::push(Utime t, const Eigen::Isometry3d& T) {
  if (!poses_.empty() && t <= poses_.back().first) return false;
  poses_.emplace_back(t, T);
  while (poses_.size() > 2 && t - poses_.front().first > keep_) poses_.pop_front();
  return true;
}

inline std::optional<Eigen::Isometry3d> PoseHistory::at(Utime t) const {
  if (poses_.empty()) return std::nullopt;
  if (t <= poses_.front().first) return poses_.front().second;
  if (t >= poses_.back().first) return poses_.back().second;
  for (size_t i = 1; i < poses_.size(); ++i) {
    if (poses_[i].first < t) continue;
    const auto& [ta, A] = poses_[i - 1];
    const auto& [tb, B] = poses_[i];
    const double w = static_cast<double>(t - ta) / static_cast<double>(tb - ta);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(A.linear()).slerp(w, Eigen::Quaterniond(B.linear())).toRotationMatrix();
    T.translation() = (1 - w) * A.translation() + w * B.translation();
    return T;
  }
  return poses_.back().second;
}

inline bool push_checked(PoseHistory& h, UtimeGate& gate, Utime t, const Eigen::Isometry3d& T, Utime now,
                         StatusCounters& status) {
  std::string why;
  const UtimeGate::Verdict v = gate.admit(t, now, &why);
  if (v == UtimeGate::Verdict::Reject) {
    status.drop_bad_input(why);
    return false;
  }
  if (v == UtimeGate::Verdict::Reanchor) {
    status.count("ARM_STATE: time re-anchored");
    h.clear();
  }
  return h.push(t, T);
}

}  // namespace tandem
