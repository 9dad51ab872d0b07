#include "tandem/arm_kinematics.hpp"

#include "tandem/frames.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tandem {

namespace {

constexpr double kTwoPi = 2 * M_PI;
constexpr double kLimitTol = 1e-10;      // rad: an angle this far past a limit is on it (rounding)
constexpr double kDuplicateTol = 1e-7;   // rad: branches that coincide at a singularity (sqrt(eps) apart)
constexpr double kUndetermined = 1e-12;  // below this the angle is not determined: take the seed's
constexpr double kReachTol = 1e-10;      // |cos| this far past 1 is rounding, not out of reach

// Standard DH link transform from cos/sin of the joint angle and of alpha.
Eigen::Isometry3d dh(double c, double s, double d, double a, double ca, double sa) {
  Eigen::Isometry3d T;
  T.matrix() << c, -s * ca, s * sa, a * c,  //
      s, c * ca, -c * sa, a * s,            //
      0, sa, ca, d,                         //
      0, 0, 0, 1;
  return T;
}

void reset(IkSolutions& out) {  // the rows are left as they are: only the first `count` count
  out.count = 0;
  out.singular = 0;
  out.failure = IkFailure::None;
}

std::string singular_text(unsigned bits) {
  std::string s;
  auto add = [&](unsigned bit, const char* what) {
    if (!(bits & bit)) return;
    if (!s.empty()) s += ", ";
    s += what;
  };
  add(kWristSingular, "wrist singularity");
  add(kShoulderSingular, "shoulder singularity");
  add(kElbowSingular, "elbow singularity");
  return s;
}

IkResult result_of(const IkSolutions& s, int dof) {
  IkResult r;
  r.solutions.reserve(static_cast<size_t>(s.count));
  for (int i = 0; i < s.count; ++i) r.solutions.emplace_back(Eigen::Map<const Eigen::VectorXd>(s.q[i].data(), dof));
  r.reachable = s.count > 0;
  r.singular = r.reachable && s.singular != 0;
  r.reason = r.reachable ? singular_text(s.singular) : describe(s.failure);
  return r;
}

// ---------------------------------------------------------------------------------------------
// UR e-series. Closed form after Hawkins (2013), derived for the standard DH frames:
//   p05 = p - d6 z6 (axes 5 and 6 meet there) satisfies p05 . z1 = d4, z1 = (s1, -c1, 0): q1;
//   z1 seen from the flange is (c6 s5, -s6 s5, c5): q5 and q6;
//   frame 4 then follows from the flange, and frames 1-4 are a planar 3R chain: q3, q2, q4.
// Cosines and sines are carried instead of angles where possible: atan2 is most of the cost.
class UrArm final : public ArmKinematics {
 public:
  UrArm(const std::array<double, 6>& d, const std::array<double, 6>& a, const std::array<double, 6>& alpha,
        const JointLimits& limits, std::string name)
      : ArmKinematics(limits, 6), d_(d), a_(a), name_(std::move(name)) {
    static constexpr double pattern[6] = {M_PI / 2, 0, 0, M_PI / 2, -M_PI / 2, 0};
    for (int j = 0; j < 6; ++j) {
      if (!std::isfinite(d[j]) || !std::isfinite(a[j]) || !(std::fabs(alpha[j] - pattern[j]) <= 1e-6)) {
        throw std::invalid_argument("not a UR arm: alpha must be (pi/2, 0, 0, pi/2, -pi/2, 0) and d, a finite");
      }
      // exact 0/1 rather than cos(pi/2) = 6e-17, so FK and the closed form describe the same arm
      ca_[j] = pattern[j] == 0 ? 1 : 0;
      sa_[j] = pattern[j] > 0 ? 1 : (pattern[j] < 0 ? -1 : 0);
    }
    for (double* zero : {&a_[0], &a_[3], &a_[4], &a_[5], &d_[1], &d_[2]}) {
      if (std::fabs(*zero) > 1e-9) throw std::invalid_argument("not a UR arm: a1, a4, a5, a6, d2 and d3 must be 0");
      *zero = 0;
    }
    if (std::fabs(a_[1]) < 1e-6 || std::fabs(a_[2]) < 1e-6)
      throw std::invalid_argument("not a UR arm: a2 and a3 must be non-zero");
  }

  int dof() const override { return 6; }
  std::string name() const override { return name_; }

  Eigen::Isometry3d forward(const Eigen::VectorXd& q) const override {
    check_size(q, "q");
    Eigen::Isometry3d T = dh(std::cos(q[0]), std::sin(q[0]), d_[0], a_[0], ca_[0], sa_[0]);
    for (int j = 1; j < 6; ++j) T = T * dh(std::cos(q[j]), std::sin(q[j]), d_[j], a_[j], ca_[j], sa_[j]);
    return T;
  }

  void solve(const Eigen::Isometry3d& T, const Eigen::VectorXd& seed, IkSolutions& out) const override {
    reset(out);
    check_size(seed, "seed");
    if (!T.matrix().allFinite() || !seed.allFinite()) {
      out.failure = IkFailure::NonFinite;
      return;
    }
    const double d1 = d_[0], a2 = a_[1], a3 = a_[2], d4 = d_[3], d5 = d_[4], d6 = d_[5];
    const auto R = T.linear();
    const double px = T(0, 3) - d6 * R(0, 2), py = T(1, 3) - d6 * R(1, 2);
    const double r2 = px * px + py * py;
    const double rho2 = r2 - d4 * d4;  // squared distance of p05 from the plane of axes 1 and 2
    if (rho2 < -kReachTol) {
      out.failure = IkFailure::TooClose;
      return;
    }
    const double rho = std::sqrt(std::max(rho2, 0.0));
    const unsigned shoulder = rho < kSingularTol ? kShoulderSingular : 0;
    bool geometric = false;
    for (int i1 = 0; i1 < 2; ++i1) {
      if (i1 == 1 && rho < kUndetermined) break;  // both shoulder branches coincide
      // q1 = atan2(py, px) + atan2(d4, +-rho), by the angle sum (no trig)
      const double sr = i1 ? -rho : rho;
      double c1 = px * sr - py * d4, s1 = py * sr + px * d4;
      const double n1 = std::sqrt(c1 * c1 + s1 * s1);
      if (n1 > kUndetermined) {
        c1 /= n1;
        s1 /= n1;
      } else {  // p05 on the base axis (only with d4 = 0): q1 is free
        c1 = std::cos(seed[0]);
        s1 = std::sin(seed[0]);
      }
      const double t1 = std::atan2(s1, c1);
      const double u = R(0, 0) * s1 - R(1, 0) * c1, v = R(0, 1) * s1 - R(1, 1) * c1, w = R(0, 2) * s1 - R(1, 2) * c1;
      const double h = std::sqrt(u * u + v * v);  // |sin q5|
      const unsigned wrist = h < kSingularTol ? kWristSingular : 0;
      const double n5 = std::sqrt(h * h + w * w);
      const double c5 = w / n5, s5 = h / n5, t5 = std::atan2(h, w);
      double c6, s6;
      if (h > kUndetermined) {
        c6 = u / h;
        s6 = -v / h;
      } else {  // axis 6 parallel to axes 2-4: q6 is free, keep the current one (q2..q4 absorb the rest)
        c6 = std::cos(seed[5]);
        s6 = std::sin(seed[5]);
      }
      const double t6 = std::atan2(s6, c6);
      // frame 4 from the flange: x4 = c5 x5 - s5 z6 with x5 = c6 x6 - s6 y6; o4 = p05 - d5 z4, z4 = -y5,
      // y5 = s6 x6 + c6 y6. The wrist flip (q5 -> -q5, q6 -> q6 + pi) negates x4 and y5.
      const Eigen::Vector3d x5 = c6 * R.col(0) - s6 * R.col(1), y5 = s6 * R.col(0) + c6 * R.col(1);
      const Eigen::Vector3d x4 = c5 * x5 - s5 * R.col(2);
      // the planar chain in frame 1 (x1 = (c1, s1, 0), y1 = z_B): q234 and the elbow-wrist point
      const double t234 = std::atan2(x4.z(), c1 * x4.x() + s1 * x4.y());
      const double pz = T(2, 3) - d6 * R(2, 2) - d1;
      for (int i5 = 0; i5 < 2; ++i5) {
        if (i5 == 1 && h <= kUndetermined) break;  // the flip is the same solution
        const double f = i5 ? -1 : 1, fd5 = f * d5;
        const double x = c1 * (px + fd5 * y5.x()) + s1 * (py + fd5 * y5.y()), y = pz + fd5 * y5.z();
        double c3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2 * a2 * a3);
        if (std::fabs(c3) > 1 + kReachTol) continue;  // this branch's wrist cannot be reached
        geometric = true;
        c3 = std::clamp(c3, -1.0, 1.0);
        const double s3 = std::sqrt(1 - c3 * c3);
        const unsigned elbow = s3 < kSingularTol ? kElbowSingular : 0;
        const double t3 = std::atan2(s3, c3);
        // branches can only coincide where one of them degenerates
        const bool may_coincide = rho < kDuplicateTol || h < kDuplicateTol || s3 < kDuplicateTol;
        for (int i3 = 0; i3 < 2; ++i3) {
          if (i3 == 1 && s3 < kUndetermined) break;  // stretched or folded: one solution
          const double g = i3 ? -1 : 1;
          // (x, y) = Rot(q2) (a2 + a3 c3, a3 s3): q2 by the angle difference
          const double k1 = a2 + a3 * c3, k2 = a3 * g * s3;
          const double t2 = std::atan2(k1 * y - k2 * x, k1 * x + k2 * y);
          const double th[6] = {t1,     t2,
                                g * t3, wrap_angle(t234 + (i5 ? M_PI : 0) - t2 - g * t3),
                                f * t5, i5 ? wrap_angle(t6 + M_PI) : t6};
          if (add_solution(th, seed, out, may_coincide)) out.singular |= shoulder | wrist | elbow;
        }
      }
    }
    if (out.count == 0) out.failure = geometric ? IkFailure::OutsideLimits : IkFailure::OutOfReach;
  }

 private:
  std::array<double, 6> d_, a_, ca_{}, sa_{};
  std::string name_;
};

// ---------------------------------------------------------------------------------------------
class TwoLinkArm final : public ArmKinematics {
 public:
  TwoLinkArm(double l1, double l2, const JointLimits& limits) : ArmKinematics(limits, 2), l1_(l1), l2_(l2) {
    if (!(l1 > 0) || !(l2 > 0) || !std::isfinite(l1) || !std::isfinite(l2))
      throw std::invalid_argument("two-link arm: l1 and l2 must be > 0");
  }
  int dof() const override { return 2; }
  std::string name() const override { return "two_link"; }

  Eigen::Isometry3d forward(const Eigen::VectorXd& q) const override {
    check_size(q, "q");
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::AngleAxisd(q[0] + q[1], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    T.translation() << l1_ * std::cos(q[0]) + l2_ * std::cos(q[0] + q[1]),
        l1_ * std::sin(q[0]) + l2_ * std::sin(q[0] + q[1]), 0;
    return T;
  }

  // x-y position only (the arm has 2 joints): z and the orientation of the target are ignored.
  void solve(const Eigen::Isometry3d& T, const Eigen::VectorXd& seed, IkSolutions& out) const override {
    reset(out);
    check_size(seed, "seed");
    const double x = T(0, 3), y = T(1, 3);
    if (!std::isfinite(x) || !std::isfinite(y) || !seed.allFinite()) {
      out.failure = IkFailure::NonFinite;
      return;
    }
    double c2 = (x * x + y * y - l1_ * l1_ - l2_ * l2_) / (2 * l1_ * l2_);
    if (c2 > 1 + kReachTol || c2 < -1 - kReachTol) {
      out.failure = c2 > 1 ? IkFailure::OutOfReach : IkFailure::TooClose;
      return;
    }
    c2 = std::clamp(c2, -1.0, 1.0);
    const double s2 = std::sqrt(1 - c2 * c2), t2 = std::atan2(s2, c2);
    const unsigned elbow = s2 < kSingularTol ? kElbowSingular : 0;
    for (int i = 0; i < 2; ++i) {
      if (i == 1 && s2 < kUndetermined) break;
      const double g = i ? -1 : 1;
      const double k1 = l1_ + l2_ * c2, k2 = l2_ * g * s2;
      // |(k1, k2)| = distance from the base; at the base (l1 = l2) q1 is free: keep the current one
      const double k = std::sqrt(k1 * k1 + k2 * k2);
      const double t1 = k > kUndetermined ? std::atan2(k1 * y - k2 * x, k1 * x + k2 * y) : seed[0];
      const double th[2] = {t1, g * t2};
      if (add_solution(th, seed, out, s2 < kDuplicateTol))
        out.singular |= elbow | (k < kSingularTol ? kShoulderSingular : 0);
    }
    if (out.count == 0) out.failure = IkFailure::OutsideLimits;
  }

 private:
  double l1_, l2_;
};

}  // namespace

const char* describe(IkFailure f) {
  switch (f) {
    case IkFailure::None:
      return "";
    case IkFailure::OutOfReach:
      return "out of reach";
    case IkFailure::TooClose:
      return "out of reach: too close to the base axis";
    case IkFailure::OutsideLimits:
      return "outside the joint limits";
    case IkFailure::NonFinite:
      return "non-finite target or seed";
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
ArmKinematics::ArmKinematics(const JointLimits& limits, int dof) : limits_(limits) {
  const auto n = static_cast<Eigen::Index>(dof);
  if (limits.lower.size() != n || limits.upper.size() != n || limits.max_speed.size() != n ||
      limits.max_accel.size() != n) {
    throw std::invalid_argument("joint limits need " + std::to_string(dof) + " entries each");
  }
  for (int j = 0; j < dof; ++j) {
    if (!std::isfinite(limits.lower[j]) || !std::isfinite(limits.upper[j]) || !(limits.lower[j] < limits.upper[j])) {
      throw std::invalid_argument("joint " + std::to_string(j + 1) + ": lower limit must be below the upper");
    }
    if (!(limits.max_speed[j] > 0) || !(limits.max_accel[j] > 0) || !std::isfinite(limits.max_speed[j]) ||
        !std::isfinite(limits.max_accel[j])) {
      throw std::invalid_argument("joint " + std::to_string(j + 1) + ": speed and acceleration limits must be > 0");
    }
    lo_[j] = limits.lower[j];
    hi_[j] = limits.upper[j];
  }
}

void ArmKinematics::check_size(const Eigen::VectorXd& v, const char* what) const {
  if (v.size() != dof())
    throw std::invalid_argument(name() + ": " + what + " needs " + std::to_string(dof()) + " joints");
}

bool ArmKinematics::within_limits(const Eigen::VectorXd& q) const {
  check_size(q, "q");
  for (int j = 0; j < dof(); ++j)
    if (!(q[j] >= lo_[j] && q[j] <= hi_[j])) return false;
  return true;
}

bool ArmKinematics::pick(int j, double theta, double seed, double* out) const {
  const double lo = lo_[j], hi = hi_[j];
  const double k0 = std::nearbyint((seed - theta) / kTwoPi);
  const double c = theta + kTwoPi * k0;
  if (c >= lo - kLimitTol && c <= hi + kLimitTol) {  // the usual case
    *out = std::clamp(c, lo, hi);
    return true;
  }
  // |theta + 2 pi k - seed| is convex in k: the nearest representative within the limits has k0
  // clamped to the range of k the limits allow
  const double kmin = std::ceil((lo - kLimitTol - theta) / kTwoPi),
               kmax = std::floor((hi + kLimitTol - theta) / kTwoPi);
  if (kmin > kmax) return false;
  *out = std::clamp(theta + kTwoPi * std::clamp(k0, kmin, kmax), lo, hi);
  return true;
}

bool ArmKinematics::add_solution(const double* theta, const Eigen::VectorXd& seed, IkSolutions& out,
                                 bool may_coincide) const {
  const int n = dof();
  std::array<double, IkSolutions::kMaxDof> q{};
  for (int j = 0; j < n; ++j) {
    // the usual case inline: theta in [-pi, pi] a turn or less from the seed, the nearest within the limits
    const double d = seed[j] - theta[j];
    const double c = theta[j] + (d > M_PI ? kTwoPi : (d < -M_PI ? -kTwoPi : 0));
    if (d < 3 * M_PI && d > -3 * M_PI && c >= lo_[j] && c <= hi_[j]) {
      q[j] = c;
    } else if (!pick(j, theta[j], seed[j], &q[j])) {
      return false;
    }
  }
  for (int i = 0; may_coincide && i < out.count; ++i) {
    double diff = 0;
    for (int j = 0; j < n; ++j) diff = std::max(diff, std::fabs(out.q[i][j] - q[j]));
    if (diff < kDuplicateTol) return true;  // the same solution from a coinciding branch
  }
  if (out.count == IkSolutions::kMaxSolutions) return false;
  out.q[out.count++] = q;
  return true;
}

IkResult ArmKinematics::inverse(const Eigen::Isometry3d& T_B_E, const Eigen::VectorXd& seed) const {
  IkSolutions s;
  solve(T_B_E, seed, s);
  return result_of(s, dof());
}

std::optional<Eigen::VectorXd> ArmKinematics::nearest(const Eigen::Isometry3d& T_B_E, const Eigen::VectorXd& current,
                                                      IkResult* details) const {
  IkSolutions s;
  solve(T_B_E, current, s);
  if (details) *details = result_of(s, dof());
  if (s.count == 0) return std::nullopt;
  int best = 0;
  double best_d2 = INFINITY;
  for (int i = 0; i < s.count; ++i) {
    double d2 = 0;
    for (int j = 0; j < dof(); ++j) d2 += (s.q[i][j] - current[j]) * (s.q[i][j] - current[j]);
    if (d2 < best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(s.q[best].data(), dof()));
}

// ---------------------------------------------------------------------------------------------
DhTable ur10e_dh() {
  return {{0.1807, 0, 0, 0.17415, 0.11985, 0.11655},
          {0, -0.6127, -0.57155, 0, 0, 0},
          {M_PI / 2, 0, 0, M_PI / 2, -M_PI / 2, 0}};
}

std::unique_ptr<ArmKinematics> make_ur_arm(const std::array<double, 6>& d, const std::array<double, 6>& a,
                                           const std::array<double, 6>& alpha, const JointLimits& limits,
                                           const std::string& name) {
  return std::make_unique<UrArm>(d, a, alpha, limits, name);
}

std::unique_ptr<ArmKinematics> make_ur10e(const JointLimits& limits) {
  const DhTable t = ur10e_dh();
  return make_ur_arm(t.d, t.a, t.alpha, limits, "ur10e");
}

JointLimits ur10e_limits() {
  const double base = 120 * M_PI / 180, wrist = 180 * M_PI / 180;
  JointLimits l;
  l.lower = Eigen::VectorXd::Constant(6, -kTwoPi);
  l.upper = Eigen::VectorXd::Constant(6, kTwoPi);
  l.max_speed.resize(6);
  l.max_speed << base, base, wrist, wrist, wrist, wrist;
  l.max_accel = Eigen::VectorXd::Constant(6, 1.4);
  return l;
}

std::unique_ptr<ArmKinematics> make_two_link_arm(double l1, double l2, const JointLimits& limits) {
  return std::make_unique<TwoLinkArm>(l1, l2, limits);
}

// ---------------------------------------------------------------------------------------------
Eigen::Isometry3d parse_isometry(const Config& c) {
  auto p = c.numbers("position", 3, -100, 100, {"m", "translation x y z"});
  auto q = c.numbers("orientation", 4, -1, 1, {"1", "rotation as a unit quaternion w x y z"});
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  c.check(std::fabs(n - 1) <= 1e-3, "orientation", "must be a unit quaternion w, x, y, z");
  const double wxyz[4] = {q[0], q[1], q[2], q[3]};
  return make_isometry(Eigen::Vector3d(p[0], p[1], p[2]), quat_from_wxyz(wxyz));
}

ArmModel parse_arm_model(const Config& s) {
  auto vec = [](const std::vector<double>& v) {
    return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())).eval();
  };
  auto arr6 = [](const std::vector<double>& v) { return std::array<double, 6>{v[0], v[1], v[2], v[3], v[4], v[5]}; };
  ArmModel m;
  const std::string model =
      s.choice("model", {"ur10e", "two_link"}, "the kinematics: UR10e (standard DH) or the paper's two-link arm");
  m.T_U_B = parse_isometry(s.section("T_U_B", "Arm base pose in U."));
  // both model sections are read and range-checked, so a typo in the unused one is caught too
  const Config ur = s.section("ur10e", "Standard DH table of a six-joint UR arm (model: ur10e).");
  const auto d = ur.numbers("d", 6, -5, 5, {"m", "DH link offsets d"},
                            std::vector<double>{0.1807, 0, 0, 0.17415, 0.11985, 0.11655});
  const auto a =
      ur.numbers("a", 6, -5, 5, {"m", "DH link lengths a"}, std::vector<double>{0, -0.6127, -0.57155, 0, 0, 0});
  const auto alpha = ur.numbers("alpha", 6, -M_PI, M_PI, {"rad", "DH link twists alpha"},
                                std::vector<double>{M_PI / 2, 0, 0, M_PI / 2, -M_PI / 2, 0});
  const Config tl = s.section("two_link", "The planar two-link arm (model: two_link).");
  const double l1 = tl.number("l1_m", 0.001, 10, {"m", "first link length"}, 0.6),
               l2 = tl.number("l2_m", 0.001, 10, {"m", "second link length"}, 0.5);
  const size_t n = model == "ur10e" ? 6 : 2;
  const double range = kTwoPi + 1e-3;  // UR joints turn +-360 deg; the margin admits rounded values
  JointLimits L;
  L.lower = vec(s.numbers("joint_lower", n, -range, range, {"rad", "lower joint limits, one per joint"},
                          std::vector<double>(n, -kTwoPi)));
  L.upper = vec(s.numbers("joint_upper", n, -range, range, {"rad", "upper joint limits, one per joint"},
                          std::vector<double>(n, kTwoPi)));
  L.max_speed = vec(s.numbers("max_joint_speed", n, 1e-6, 10, {"rad/s", "joint speed limits, one per joint"}));
  L.max_accel =
      vec(s.numbers("max_joint_accel", n, 1e-6, 1000, {"rad/s^2", "joint acceleration limits, one per joint"}));
  for (size_t j = 0; j < n; ++j)
    s.check(L.upper[j] > L.lower[j], "joint_upper", "element " + std::to_string(j) + " must be above joint_lower's");
  try {
    m.kinematics =
        model == "ur10e" ? make_ur_arm(arr6(d), arr6(a), arr6(alpha), L, "ur10e") : make_two_link_arm(l1, l2, L);
  } catch (const std::invalid_argument& e) {
    s.fail(model, e.what());
  }
  s.finish();
  return m;
}

}  // namespace tandem
