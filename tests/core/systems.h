// Small mechanical systems whose dynamics hold sin and cos of their angles, simulated in a
// few lines for the tests of the feature libraries (basis_fit_test.cc, basis_growth_test.cc);
// scripts/basis_study.py simulates the same three, longer, for docs/learning.md.
//
//   pendulum        q'' = -(g/l) sin q - b q' + u / (m l^2), semi-implicit Euler at dt:
//                   w+ = w + dt q'',  q+ = q + dt w+. The one-step map is linear in
//                   (q, w, sin q, u): the library poly:1 + trig(q):1 holds it exactly.
//   geared arm      two joints in a vertical plane behind high-ratio gears, so that the
//                   inertia is the motors' (constant, diagonal): q1'' = (u1 - b w1 - a cos q1 -
//                   c cos(q1 + q2)) / I1, q2'' = (u2 - b w2 - c cos(q1 + q2)) / I2, the same
//                   integrator. cos(q1 + q2) = cos q1 cos q2 - sin q1 sin q2: the map is in
//                   poly:1 + trig(q1,q2):1 + trig(q1):1 * trig(q2):1.
//   double pendulum two point masses on massless rods, a torque u at the first joint, RK4
//                   at dt / 4 sampled every dt: M(q)^-1 makes the map rational in cos(q1 - q2),
//                   in no finite library.
//
// Episodes of kEpisode steps start from a random state in the start box, take a random torque
// held for hold steps, and end early where a state leaves its keep box, so that every data
// set covers the same region; targets carry N(0, noise^2) measurement noise.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace cml::testing {

inline constexpr int kEpisode = 50;  // steps: 1 s at dt

struct SystemData {
  std::vector<std::string> state, action;
  Eigen::MatrixXd S, A, Y;  // rows of s_t, a_t, s_{t+1} (+ noise)
};

// One step of a system: s (n_s), a (n_a) -> s+.
using Step = std::function<Eigen::VectorXd(const Eigen::VectorXd&, const Eigen::VectorXd&)>;

inline SystemData Simulate(std::vector<std::string> state, std::vector<std::string> action,
                           const Step& step, const Eigen::VectorXd& start_box,
                           const Eigen::VectorXd& keep_box, double torque, int rows, int hold,
                           double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> normal;
  const int n_s = static_cast<int>(state.size()), n_a = static_cast<int>(action.size());
  SystemData d{std::move(state), std::move(action), Eigen::MatrixXd(rows, n_s),
               Eigen::MatrixXd(rows, n_a), Eigen::MatrixXd(rows, n_s)};
  const auto random_start = [&] {
    return Eigen::VectorXd(start_box.array() *
                           Eigen::ArrayXd::NullaryExpr(n_s, [&] { return uniform(rng); }));
  };
  Eigen::VectorXd s = random_start(), a(n_a);
  for (int t = 0; t < rows; ++t) {
    if (t % hold == 0) {
      for (int j = 0; j < n_a; ++j) a[j] = torque * uniform(rng);
    }
    const Eigen::VectorXd next = step(s, a);
    d.S.row(t) = s.transpose();
    d.A.row(t) = a.transpose();
    for (int i = 0; i < n_s; ++i) d.Y(t, i) = next[i] + noise * normal(rng);
    const bool leaves = (next.cwiseAbs().array() > keep_box.array()).any();
    s = leaves || (t + 1) % kEpisode == 0 ? random_start() : next;
  }
  return d;
}

inline constexpr double kDt = 0.02;

inline SystemData Pendulum(int rows, unsigned seed, double noise = 1e-4) {
  const double g_l = 9.81, b = 0.5, inv_ml2 = 2.0;
  const Step step = [=](const Eigen::VectorXd& s, const Eigen::VectorXd& a) {
    const double w = s[1] + kDt * (-g_l * std::sin(s[0]) - b * s[1] + inv_ml2 * a[0]);
    return Eigen::Vector2d(s[0] + kDt * w, w).eval();
  };
  return Simulate({"q", "w"}, {"u"}, step, Eigen::Vector2d(3.0, 4.0), Eigen::Vector2d(3.5, 10.0),
                  3.0, rows, 5, noise, seed);
}

inline SystemData GearedArm(int rows, unsigned seed, double noise = 1e-4) {
  const double a1 = 6.0, c = 3.0, b = 0.8, i1 = 1.5, i2 = 0.8;
  const Step step = [=](const Eigen::VectorXd& s, const Eigen::VectorXd& u) {
    const double q1 = s[0], q2 = s[1], w1 = s[2], w2 = s[3];
    const double g12 = c * std::cos(q1 + q2);
    const double v1 = w1 + kDt * (u[0] - b * w1 - a1 * std::cos(q1) - g12) / i1;
    const double v2 = w2 + kDt * (u[1] - b * w2 - g12) / i2;
    return Eigen::Vector4d(q1 + kDt * v1, q2 + kDt * v2, v1, v2).eval();
  };
  return Simulate({"q1", "q2", "w1", "w2"}, {"u1", "u2"}, step, Eigen::Vector4d(3.0, 3.0, 3.0, 3.0),
                  Eigen::Vector4d(3.5, 3.5, 8.0, 8.0), 8.0, rows, 5, noise, seed);
}

// The double pendulum's accelerations (unit lengths, masses m1 = 2, m2 = 1, g = 9.81).
inline Eigen::Vector4d DoublePendulumRate(const Eigen::Vector4d& s, double u) {
  const double m1 = 2.0, m2 = 1.0, g = 9.81, b = 0.2;
  const double q1 = s[0], q2 = s[1], w1 = s[2], w2 = s[3], d = q1 - q2;
  const double den = 2 * m1 + m2 - m2 * std::cos(2 * d);
  const double a1 = (-g * (2 * m1 + m2) * std::sin(q1) - m2 * g * std::sin(q1 - 2 * q2) -
                     2 * std::sin(d) * m2 * (w2 * w2 + w1 * w1 * std::cos(d))) /
                        den +
                    u - b * w1;
  const double a2 =
      (2 * std::sin(d) *
       (w1 * w1 * (m1 + m2) + g * (m1 + m2) * std::cos(q1) + w2 * w2 * m2 * std::cos(d))) /
          den -
      b * w2;
  return Eigen::Vector4d(w1, w2, a1, a2);
}

inline SystemData DoublePendulum(int rows, unsigned seed, double noise = 1e-4) {
  const Step step = [](const Eigen::VectorXd& s, const Eigen::VectorXd& a) {
    Eigen::Vector4d x = s;
    const double h = kDt / 4;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector4d k1 = DoublePendulumRate(x, a[0]);
      const Eigen::Vector4d k2 = DoublePendulumRate(x + h / 2 * k1, a[0]);
      const Eigen::Vector4d k3 = DoublePendulumRate(x + h / 2 * k2, a[0]);
      const Eigen::Vector4d k4 = DoublePendulumRate(x + h * k3, a[0]);
      x += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    }
    return Eigen::VectorXd(x);
  };
  return Simulate({"q1", "q2", "w1", "w2"}, {"u"}, step, Eigen::Vector4d(2.0, 2.0, 2.0, 2.0),
                  Eigen::Vector4d(3.0, 3.0, 10.0, 10.0), 4.0, rows, 5, noise, seed);
}

// Held-out one-step nMSE of a prediction: mean over outputs of MSE / variance.
inline double Nmse(const Eigen::MatrixXd& predicted, const Eigen::MatrixXd& actual) {
  double sum = 0;
  for (Eigen::Index i = 0; i < actual.cols(); ++i) {
    const double var = (actual.col(i).array() - actual.col(i).mean()).square().mean();
    sum +=
        (predicted.col(i) - actual.col(i)).squaredNorm() / static_cast<double>(actual.rows()) / var;
  }
  return sum / static_cast<double>(actual.cols());
}

}  // namespace cml::testing
