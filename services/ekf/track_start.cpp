#include "track_start.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace tandem::ekf {

std::optional<TrackStart> TrackStarter::add(Utime t, const Eigen::Vector2d& z, double sigma) {
  // keep the window by stamp (fixes may arrive out of stamp order)
  const auto at = std::upper_bound(fixes_.begin(), fixes_.end(), t, [](Utime u, const Fix& f) { return u < f.t; });
  fixes_.insert(at, Fix{t, z});
  const Utime newest = fixes_.back().t;
  while (!fixes_.empty() &&
         (to_seconds(newest - fixes_.front().t) > p_.window_s || fixes_.size() > TrackStartParams::kMaxFixes))
    fixes_.pop_front();
  const int n = static_cast<int>(fixes_.size());
  if (n < p_.min_fixes) return std::nullopt;

  // the line through two of the fixes with the most members (each pair's line: 28 for 8 fixes)
  const double tol = p_.tolerance_m + 3 * sigma;
  auto residual = [&](int a, const Eigen::Vector2d& v, int k) {
    return (fixes_[k].z - (fixes_[a].z + v * to_seconds(fixes_[k].t - fixes_[a].t))).norm();
  };
  int best_members = 0;
  double best_spread = 0;
  std::vector<int> best;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const double dt = to_seconds(fixes_[j].t - fixes_[i].t);
      if (dt < 0.05) continue;
      const Eigen::Vector2d v = (fixes_[j].z - fixes_[i].z) / dt;
      if (v.norm() > p_.max_speed_mps) continue;
      std::vector<int> members;
      double spread = 0;
      for (int k = 0; k < n; ++k) {
        const double r = residual(i, v, k);
        if (r <= tol) {
          members.push_back(k);
          spread += r;
        }
      }
      const int m = static_cast<int>(members.size());
      if (m > best_members || (m == best_members && spread < best_spread)) {
        best_members = m;
        best_spread = spread;
        best = std::move(members);
      }
    }
  if (best_members < p_.min_fixes || best.back() != n - 1) return std::nullopt;  // the newest must agree
  const Utime tn = fixes_[best.back()].t;
  if (to_seconds(tn - fixes_[best.front()].t) < p_.min_span_s) return std::nullopt;

  // least squares per axis: z = p + v (t - tn), so p is the position at the newest member
  double s0 = 0, s1 = 0, s2 = 0;
  Eigen::Vector2d sz = Eigen::Vector2d::Zero(), stz = Eigen::Vector2d::Zero();
  for (int k : best) {
    const double u = to_seconds(fixes_[k].t - tn);
    s0 += 1;
    s1 += u;
    s2 += u * u;
    sz += fixes_[k].z;
    stz += u * fixes_[k].z;
  }
  const double det = s0 * s2 - s1 * s1;
  TrackStart out;
  out.utime = tn;
  out.members = best_members;
  out.v = (s0 * stz - s1 * sz) / det;
  out.p = (sz - s1 * out.v) / s0;
  // (X'X)^-1 sigma^2 on each axis, the axes independent; the residuals' own spread if it is larger
  double r2 = 0;
  for (int k : best) r2 += (fixes_[k].z - (out.p + out.v * to_seconds(fixes_[k].t - tn))).squaredNorm();
  const double dof = std::max(1.0, 2.0 * (s0 - 2));
  const double var = std::max(sigma * sigma, r2 / dof);
  out.P.setZero();
  out.P.topLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * var * s2 / det;
  out.P.bottomRightCorner<2, 2>() = Eigen::Matrix2d::Identity() * var * s0 / det;
  out.P.topRightCorner<2, 2>() = out.P.bottomLeftCorner<2, 2>() = Eigen::Matrix2d::Identity() * -var * s1 / det;
  return out;
}

}  // namespace tandem::ekf
