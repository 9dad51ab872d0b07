// Arm kinematics: UR10e FK against the DH table, FK(IK(T)) = T over random poses, nearest(),
// unreachable / singular / limited targets, the planar two-link arm, the arm_model profile section.
#include <tandem/arm_kinematics.hpp>
#include <tandem/frames.hpp>
#include <tandem/rng.hpp>

#include <catch2/catch.hpp>

#include <cstdio>
#include <map>

using namespace tandem;
using Catch::Matchers::Contains;

namespace {

struct PoseError {
  double position, angle;
};
PoseError pose_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  // AngleAxis goes through a quaternion: accurate for tiny angles, unlike acos of the trace
  return {(a.translation() - b.translation()).norm(), Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle()};
}

double wrapped_distance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  double m = 0;
  for (Eigen::Index j = 0; j < a.size(); ++j) m = std::max(m, std::fabs(wrap_angle(a[j] - b[j])));
  return m;
}

Eigen::VectorXd random_q(Rng& rng, int n, double range) {
  Eigen::VectorXd q(n);
  for (int j = 0; j < n; ++j) q[j] = rng.uniform(-range, range);
  return q;
}

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd q(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) q[i++] = x;
  return q;
}

JointLimits uniform_limits(int n, double range) {
  return {Eigen::VectorXd::Constant(n, -range), Eigen::VectorXd::Constant(n, range), Eigen::VectorXd::Constant(n, 1.0),
          Eigen::VectorXd::Constant(n, 1.0)};
}

// Every solution reproduces T and lies within the limits.
void check_solutions(const ArmKinematics& arm, const IkResult& r, const Eigen::Isometry3d& T) {
  for (const auto& q : r.solutions) {
    const PoseError e = pose_error(arm.forward(q), T);
    CHECK(e.position < 1e-9);
    CHECK(e.angle < 1e-9);
    CHECK(arm.within_limits(q));
  }
}

}  // namespace

TEST_CASE("ur10e: FK at q = 0 is the arm stretched out along base x") {
  auto arm = make_ur10e(ur10e_limits());
  REQUIRE(arm->dof() == 6);
  // q = 0: T1 = Tz(d1) Rx(pi/2) turns z1 to -y_B; T2, T3 = Tx(a2), Tx(a3) run along x_B; T4 = Tz(d4) Rx(pi/2)
  // steps d4 along -y_B and turns z4 to -z_B; T5 = Tz(d5) Rx(-pi/2) steps d5 down and turns z5 to -y_B;
  // T6 = Tz(d6) steps d6 along -y_B. So the flange is at
  //   x = a2 + a3 = -0.6127 - 0.57155 = -1.18425   (stretched along x; negative as UR's a2, a3 are)
  //   y = -(d4 + d6) = -(0.17415 + 0.11655) = -0.2907
  //   z = d1 - d5 = 0.1807 - 0.11985 = 0.06085
  // with orientation Rot_x(pi/2): flange x = base x, flange z = -base y.
  const Eigen::Isometry3d T = arm->forward(Eigen::VectorXd::Zero(6));
  CHECK((T.translation() - Eigen::Vector3d(-1.18425, -0.2907, 0.06085)).norm() < 1e-12);
  CHECK((T.linear() - Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix()).norm() < 1e-12);
  CHECK_THROWS_AS(arm->forward(Eigen::VectorXd::Zero(5)), std::invalid_argument);
  CHECK_THROWS_AS(arm->inverse(T, Eigen::VectorXd::Zero(2)), std::invalid_argument);
}

TEST_CASE("ur10e: FK(IK(T)) = T over 10000 random reachable poses, the generating q among the solutions") {
  auto arm = make_ur10e(ur10e_limits());
  Rng rng(11);
  std::map<int, int> per_pose;
  double worst_position = 0, worst_angle = 0;
  int singular = 0, seed_far = 0;
  const int n = 10000;
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd q = random_q(rng, 6, M_PI);
    const Eigen::VectorXd seed = random_q(rng, 6, 2 * M_PI);
    const Eigen::Isometry3d T = arm->forward(q);
    const IkResult r = arm->inverse(T, seed);
    REQUIRE(r.reachable);
    REQUIRE(r.solutions.size() <= 8);
    per_pose[static_cast<int>(r.solutions.size())]++;
    singular += r.singular;
    bool found = false;
    for (const auto& s : r.solutions) {
      const PoseError e = pose_error(arm->forward(s), T);
      worst_position = std::max(worst_position, e.position);
      worst_angle = std::max(worst_angle, e.angle);
      REQUIRE(arm->within_limits(s));
      found = found || wrapped_distance(s, q) < 1e-7;
      // each angle is the representative nearest the seed, unless that one is outside +-2 pi
      for (int j = 0; j < 6; ++j) {
        if (std::fabs(s[j] - seed[j]) <= M_PI + 1e-9) continue;
        ++seed_far;
        const double other = s[j] + (seed[j] > s[j] ? 2 * M_PI : -2 * M_PI);
        CHECK(std::fabs(other) > 2 * M_PI);
      }
    }
    CHECK(found);
  }
  std::printf("ur10e IK over %d random poses: solutions per pose", n);
  for (const auto& [count, poses] : per_pose) std::printf("  %d: %d", count, poses);
  std::printf(
      "\n  worst FK(IK) error %.2e m, %.2e rad; %d near-singular; %d angles held off the nearest representative by the "
      "limits\n",
      worst_position, worst_angle, singular, seed_far);
  CHECK(worst_position < 1e-9);
  CHECK(worst_angle < 1e-9);
  // fewer than 8 where a wrist branch's elbow cannot reach (a numeric search from 300 random starts
  // per pose found no solution beyond these)
  CHECK(per_pose[8] > n * 7 / 10);
}

TEST_CASE("ur10e: nearest() from close to the generating q returns it") {
  auto arm = make_ur10e(ur10e_limits());
  Rng rng(12);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::VectorXd q = random_q(rng, 6, M_PI);
    Eigen::VectorXd current = q + random_q(rng, 6, 1e-3);
    // a joint a full turn away: nearest must answer in the current turn
    const int j = rng.index(6);
    if (std::fabs(q[j]) > 0.01) current[j] += q[j] < 0 ? 2 * M_PI : -2 * M_PI;
    IkResult details;
    const auto best = arm->nearest(arm->forward(q), current, &details);
    REQUIRE(best);
    CHECK(details.reachable);
    CHECK(wrapped_distance(*best, q) < 1e-7);
    CHECK((*best - current).cwiseAbs().maxCoeff() < 2e-3);
  }
}

TEST_CASE("ur10e: unreachable targets give no solution and a reason") {
  auto arm = make_ur10e(ur10e_limits());
  const Eigen::VectorXd seed = Eigen::VectorXd::Zero(6);
  Eigen::Isometry3d far = Eigen::Isometry3d::Identity();
  far.translation() << 2.0, 0.0, 0.3;  // 2 m away, beyond the 1.3 m reach
  const IkResult r = arm->inverse(far, seed);
  CHECK_FALSE(r.reachable);
  CHECK(r.solutions.empty());
  CHECK_THAT(r.reason, Contains("out of reach"));

  // the wrist centre inside the d4 cylinder around the base axis
  Eigen::Isometry3d close = Eigen::Isometry3d::Identity();
  close.translation() << 0.02, 0.0, 0.8;
  IkResult details;
  CHECK_FALSE(arm->nearest(close, seed, &details));
  CHECK_THAT(details.reason, Contains("too close to the base axis"));

  Eigen::Isometry3d bad = far;
  bad.translation().x() = NAN;
  CHECK_THAT(arm->inverse(bad, seed).reason, Contains("non-finite"));
}

TEST_CASE("ur10e: a wrist-singular target is flagged, its solutions valid with q6 from the seed") {
  auto arm = make_ur10e(ur10e_limits());
  const Eigen::VectorXd q = vec({0.3, -1.2, 1.5, -0.8, 0.0, 0.7});
  const Eigen::VectorXd seed = vec({0.25, -1.1, 1.4, -0.7, 0.1, 1.9});
  const Eigen::Isometry3d T = arm->forward(q);
  const IkResult r = arm->inverse(T, seed);
  REQUIRE(r.reachable);
  CHECK(r.singular);
  CHECK_THAT(r.reason, Contains("wrist singularity"));
  check_solutions(*arm, r, T);
  int at_singularity = 0;
  for (const auto& s : r.solutions) {
    if (std::fabs(std::sin(s[4])) > 1e-9) continue;
    ++at_singularity;
    CHECK(s[5] == Approx(seed[5]).margin(1e-12));  // q6 undetermined: the seed's
  }
  CHECK(at_singularity == 2);  // the singular shoulder branch: elbow up/down, the wrist flip coincides
  std::printf("wrist-singular target: %zu solutions\n", r.solutions.size());
  // nearest: the generating shoulder, q5 = 0 and the seed's q6 (axes 2, 3, 4 and 6 are parallel
  // there, so q2..q4 move to keep the flange where it is)
  const auto best = arm->nearest(T, seed);
  REQUIRE(best);
  CHECK((*best)[0] == Approx(q[0]).margin(1e-9));
  CHECK(std::fabs((*best)[4]) < 1e-9);
  CHECK((*best)[5] == Approx(seed[5]).margin(1e-12));
}

TEST_CASE("ur10e: shoulder and elbow singular targets are flagged, solutions valid") {
  auto arm = make_ur10e(ur10e_limits());
  const DhTable dh = ur10e_dh();
  // shoulder: the wrist centre in the plane of axes 1 and 2, a2 c2 + a3 c23 + d5 s234 = 0
  const double q2 = -M_PI / 2 - 0.3, q3 = 0.6;
  const double s234 = -(dh.a[1] * std::cos(q2) + dh.a[2] * std::cos(q2 + q3)) / dh.d[4];
  const Eigen::VectorXd qs = vec({0.4, q2, q3, std::asin(s234) - q2 - q3, 0.8, 0.3});
  const Eigen::Isometry3d Ts = arm->forward(qs);
  const IkResult rs = arm->inverse(Ts, qs);
  REQUIRE(rs.reachable);
  CHECK(rs.singular);
  CHECK_THAT(rs.reason, Contains("shoulder singularity"));
  check_solutions(*arm, rs, Ts);

  // elbow: stretched out (q3 = 0)
  const Eigen::VectorXd qe = vec({-0.5, -0.7, 0.0, 0.4, 1.1, -0.2});
  const Eigen::Isometry3d Te = arm->forward(qe);
  const IkResult re = arm->inverse(Te, qe);
  REQUIRE(re.reachable);
  CHECK(re.singular);
  CHECK_THAT(re.reason, Contains("elbow singularity"));
  check_solutions(*arm, re, Te);
  const auto best = arm->nearest(Te, qe);
  REQUIRE(best);
  CHECK((*best - qe).norm() < 1e-6);
}

TEST_CASE("ur10e: joint limits remove solutions and pick the representative") {
  JointLimits tight = ur10e_limits();
  tight.lower[0] = -0.2;
  tight.upper[0] = 0.2;
  auto arm = make_ur10e(tight);
  const Eigen::VectorXd seed = Eigen::VectorXd::Zero(6);
  // base at 1.0 rad: every solution has q1 = 1.0 or the other shoulder, both outside [-0.2, 0.2]
  const IkResult r = arm->inverse(arm->forward(vec({1.0, -1.2, 1.5, -0.8, 0.9, 0.7})), seed);
  CHECK_FALSE(r.reachable);
  CHECK_THAT(r.reason, Contains("outside the joint limits"));
  IkResult details;
  CHECK_FALSE(arm->nearest(arm->forward(vec({1.0, -1.2, 1.5, -0.8, 0.9, 0.7})), seed, &details));
  CHECK_THAT(details.reason, Contains("outside the joint limits"));
  // within them: only the solutions with q1 inside remain
  const Eigen::Isometry3d T = arm->forward(vec({0.1, -1.2, 1.5, -0.8, 0.9, 0.7}));
  const IkResult ok = arm->inverse(T, seed);
  REQUIRE(ok.reachable);
  CHECK(ok.solutions.size() == 4);
  check_solutions(*arm, ok, T);

  // wrist 3 limited to [0, 2 pi]: q6 = -1 comes back as 2 pi - 1 although the seed is at -0.5
  JointLimits w3 = ur10e_limits();
  w3.lower[5] = 0;
  auto arm3 = make_ur10e(w3);
  const Eigen::VectorXd q = vec({0.1, -1.2, 1.5, -0.8, 0.9, -1.0});
  Eigen::VectorXd seed3 = q;
  seed3[5] = -0.5;
  int matched = 0;
  for (const auto& s : arm3->inverse(arm3->forward(q), seed3).solutions) {
    if ((s.head<5>() - q.head<5>()).norm() > 1e-9) continue;
    ++matched;
    CHECK(s[5] == Approx(2 * M_PI - 1.0).margin(1e-9));
  }
  CHECK(matched == 1);
}

TEST_CASE("ur_arm: a table without UR structure is refused") {
  DhTable t = ur10e_dh();
  t.alpha[1] = 0.1;
  CHECK_THROWS_AS(make_ur_arm(t.d, t.a, t.alpha, ur10e_limits()), std::invalid_argument);
  t = ur10e_dh();
  t.d[1] = 0.05;
  CHECK_THROWS_AS(make_ur_arm(t.d, t.a, t.alpha, ur10e_limits()), std::invalid_argument);
  JointLimits bad = ur10e_limits();
  bad.max_speed[2] = 0;
  CHECK_THROWS_AS(make_ur10e(bad), std::invalid_argument);
  CHECK_THROWS_AS(make_ur10e(uniform_limits(5, 1)), std::invalid_argument);
  // UR10 (CB3) lengths: the same closed form
  const DhTable cb3{{0.1273, 0, 0, 0.163941, 0.1157, 0.0922}, {0, -0.612, -0.5723, 0, 0, 0}, t.alpha};
  auto ur10 = make_ur_arm(cb3.d, cb3.a, cb3.alpha, ur10e_limits(), "ur10");
  Rng rng(5);
  for (int i = 0; i < 200; ++i) {
    const Eigen::VectorXd q = random_q(rng, 6, M_PI);
    const Eigen::Isometry3d T = ur10->forward(q);
    const IkResult r = ur10->inverse(T, q);
    REQUIRE(r.reachable);
    check_solutions(*ur10, r, T);
  }
}

TEST_CASE("two_link: reach, both solutions, unreachable inside and outside, round trip") {
  const double l1 = 0.5, l2 = 0.3;
  auto arm = make_two_link_arm(l1, l2, uniform_limits(2, M_PI));
  REQUIRE(arm->dof() == 2);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(2);
  auto at = [](double x, double y, double z = 0) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() << x, y, z;
    return T;
  };
  // stretched: one solution, at the (elbow) singularity
  const IkResult full = arm->inverse(at(l1 + l2, 0), zero);
  REQUIRE(full.reachable);
  CHECK(full.singular);
  REQUIRE(full.solutions.size() == 1);
  CHECK(full.solutions[0].norm() < 1e-6);

  // elbow up and down; z and orientation are ignored
  const Eigen::VectorXd q = vec({0.4, 0.9});
  Eigen::Isometry3d T = arm->forward(q);
  CHECK(T.translation().x() == Approx(l1 * std::cos(0.4) + l2 * std::cos(1.3)));
  CHECK(T.translation().y() == Approx(l1 * std::sin(0.4) + l2 * std::sin(1.3)));
  T.translation().z() = 0.7;
  T.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const IkResult r = arm->inverse(T, zero);
  REQUIRE(r.reachable);
  CHECK_FALSE(r.singular);
  REQUIRE(r.solutions.size() == 2);
  CHECK(((r.solutions[0] - q).norm() < 1e-12 || (r.solutions[1] - q).norm() < 1e-12));
  CHECK(r.solutions[0][1] == Approx(-r.solutions[1][1]));
  for (const auto& s : r.solutions)
    CHECK((arm->forward(s).translation().head<2>() - T.translation().head<2>()).norm() < 1e-12);

  const IkResult out = arm->inverse(at(0.81, 0), zero);
  CHECK_FALSE(out.reachable);
  CHECK_THAT(out.reason, Contains("out of reach"));
  const IkResult in = arm->inverse(at(0.1, 0.05), zero);
  CHECK_FALSE(in.reachable);
  CHECK_THAT(in.reason, Contains("too close"));

  Rng rng(3);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::VectorXd qi = random_q(rng, 2, M_PI);
    const Eigen::Isometry3d Ti = arm->forward(qi);
    const IkResult ri = arm->inverse(Ti, zero);
    REQUIRE(ri.reachable);
    bool found = false;
    for (const auto& s : ri.solutions) {
      CHECK((arm->forward(s).translation() - Ti.translation()).norm() < 1e-9);
      found = found || wrapped_distance(s, qi) < 1e-7;
    }
    CHECK(found);
    const auto best = arm->nearest(Ti, qi + vec({1e-3, -1e-3}));
    REQUIRE(best);
    CHECK(wrapped_distance(*best, qi) < 1e-7);
  }
  // equal links at the base: q1 free, the seed's
  auto equal = make_two_link_arm(0.4, 0.4, uniform_limits(2, M_PI));
  const IkResult base = equal->inverse(at(0, 0), vec({0.6, 0}));
  REQUIRE(base.reachable);
  CHECK_THAT(base.reason, Contains("shoulder singularity"));
  CHECK(base.solutions[0][0] == Approx(0.6));
}

namespace {

// The profile section (the reference values; the same text goes into deploy/profiles/sim.yaml).
std::string arm_model_yaml(const std::string& model, const std::string& lower =
                                                         "[-6.283185307179586, -6.283185307179586, "
                                                         "-6.283185307179586, -6.283185307179586, "
                                                         "-6.283185307179586, -6.283185307179586]") {
  return "arm_model:\n"
         "  model: " +
         model +
         "\n"
         "  T_U_B: {position: [0.8, -1.1, 1.25], orientation: [0.0, 1.0, 0.0, 0.0]}\n"
         "  ur10e:\n"
         "    d: [0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655]\n"
         "    a: [0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0]\n"
         "    alpha: [1.5707963267948966, 0.0, 0.0, 1.5707963267948966, -1.5707963267948966, 0.0]\n"
         "  two_link: {l1_m: 0.6127, l2_m: 0.57155}\n"
         "  joint_lower: " +
         lower +
         "\n"
         "  joint_upper: [6.283185307179586, 6.283185307179586, 6.283185307179586, 6.283185307179586, "
         "6.283185307179586, 6.283185307179586]\n"
         "  max_joint_speed: [2.0943951023931953, 2.0943951023931953, 3.141592653589793, 3.141592653589793, "
         "3.141592653589793, 3.141592653589793]\n"
         "  max_joint_accel: [1.4, 1.4, 1.4, 1.4, 1.4, 1.4]\n";
}

}  // namespace

TEST_CASE("parse_arm_model: a good section builds the UR10e and T_U_B") {
  const Config c = Config::load_string(arm_model_yaml("ur10e"), "sim.yaml");
  const ArmModel m = parse_arm_model(c.section("arm_model"));
  REQUIRE(m.kinematics);
  CHECK(m.kinematics->name() == "ur10e");
  CHECK(m.kinematics->dof() == 6);
  CHECK((m.T_U_B.translation() - Eigen::Vector3d(0.8, -1.1, 1.25)).norm() < 1e-12);
  CHECK((m.T_U_B.linear() * Eigen::Vector3d::UnitZ() + Eigen::Vector3d::UnitZ()).norm() < 1e-12);  // base upside down
  auto ref = make_ur10e(ur10e_limits());
  const Eigen::VectorXd q = vec({0.1, -1.0, 1.2, -0.5, 0.7, 0.2});
  CHECK(pose_error(m.kinematics->forward(q), ref->forward(q)).position < 1e-12);
  CHECK((m.kinematics->limits().max_speed - ur10e_limits().max_speed).norm() < 1e-12);
  CHECK((m.kinematics->limits().max_accel - ur10e_limits().max_accel).norm() < 1e-12);
}

TEST_CASE("parse_arm_model: wrong lengths, an unknown model, a bad table and unknown keys name the key") {
  const std::string two = "[-3.1, -3.1]";
  // two_link has 2 joints: the 6-entry lists are the wrong length
  CHECK_THROWS_WITH(
      parse_arm_model(Config::load_string(arm_model_yaml("two_link", two), "sim.yaml").section("arm_model")),
      Contains("sim.yaml") && Contains("arm_model.joint_upper") && Contains("must have 2"));
  CHECK_THROWS_WITH(parse_arm_model(Config::load_string(arm_model_yaml("ur10e", two), "sim.yaml").section("arm_model")),
                    Contains("arm_model.joint_lower") && Contains("must have 6"));
  CHECK_THROWS_AS(parse_arm_model(Config::load_string(arm_model_yaml("ur5"), "sim.yaml").section("arm_model")),
                  ConfigError);
  CHECK_THROWS_WITH(parse_arm_model(Config::load_string(arm_model_yaml("ur5"), "sim.yaml").section("arm_model")),
                    Contains("arm_model.model") && Contains("not one of"));
  std::string text = arm_model_yaml("ur10e");
  text.replace(text.find("alpha: [1.5707963267948966"), 26, "alpha: [1.2");
  CHECK_THROWS_WITH(parse_arm_model(Config::load_string(text, "sim.yaml").section("arm_model")),
                    Contains("arm_model.ur10e") && Contains("not a UR arm"));
  CHECK_THROWS_WITH(
      parse_arm_model(Config::load_string(arm_model_yaml("ur10e") + "  extra: 1\n", "sim.yaml").section("arm_model")),
      Contains("arm_model.extra") && Contains("unknown key"));
}

TEST_CASE("parse_arm_model: two_link reads its lengths, the UR section is still checked") {
  const std::string text =
      "arm_model:\n"
      "  model: two_link\n"
      "  T_U_B: {position: [0, 0, 0], orientation: [1, 0, 0, 0]}\n"
      "  ur10e: {d: [0.1807, 0, 0, 0.17415, 0.11985, 0.11655], a: [0, -0.6127, -0.57155, 0, 0, 0], alpha: "
      "[1.5707963267948966, 0, 0, 1.5707963267948966, -1.5707963267948966, 0]}\n"
      "  two_link: {l1_m: 0.5, l2_m: 0.3}\n"
      "  joint_lower: [-3.1, -3.1]\n"
      "  joint_upper: [3.1, 3.1]\n"
      "  max_joint_speed: [1, 1]\n"
      "  max_joint_accel: [2, 2]\n";
  const ArmModel m = parse_arm_model(Config::load_string(text, "p.yaml").section("arm_model"));
  CHECK(m.kinematics->name() == "two_link");
  CHECK(m.kinematics->forward(Eigen::VectorXd::Zero(2)).translation().x() == Approx(0.8));
  std::string bad = text;
  bad.replace(bad.find("l2_m: 0.3"), 9, "l2_m: -1");
  CHECK_THROWS_WITH(parse_arm_model(Config::load_string(bad, "p.yaml").section("arm_model")),
                    Contains("arm_model.two_link.l2_m"));
  bad = text;
  bad.replace(bad.find("joint_upper: [3.1, 3.1]"), 23, "joint_upper: [3.1, -3.2]");
  CHECK_THROWS_WITH(parse_arm_model(Config::load_string(bad, "p.yaml").section("arm_model")),
                    Contains("arm_model.joint_upper"));
}
