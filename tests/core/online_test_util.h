// A planted system for the online learner's tests: states x1, x2, action u, and the next
// states of
//   x1' = 0.9 x1 + 0.1 x2 + 0.05 u + e1
//   x2' = -0.2 x1 + 0.8 x2 + gain u + 0.3 x1 u + e2,    e ~ N(0, 0.01^2),
// from inputs drawn uniformly in [-1, 1] (a well-conditioned design); degree 2 gives 9
// features. gain is the context a test may change mid-run.
#pragma once

#include <Eigen/Dense>
#include <random>
#include <string>
#include <vector>

namespace cml::testing {

inline const std::vector<std::string> kOnlineState = {"x1", "x2"};
inline const std::vector<std::string> kOnlineAction = {"u"};
inline const std::vector<std::string> kOnlineTargets = {"x1", "x2"};

// n rows of z = [x1, x2, u] and y = [x1', x2'], drawn from rng.
inline void PlantedRows(int n, std::mt19937& rng, double gain, Eigen::MatrixXd& Z,
                        Eigen::MatrixXd& Y) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.01);
  Z.resize(n, 3);
  Y.resize(n, 2);
  for (int i = 0; i < n; ++i) {
    const double x1 = uniform(rng), x2 = uniform(rng), u = uniform(rng);
    Z.row(i) << x1, x2, u;
    Y(i, 0) = 0.9 * x1 + 0.1 * x2 + 0.05 * u + noise(rng);
    Y(i, 1) = -0.2 * x1 + 0.8 * x2 + gain * u + 0.3 * x1 * u + noise(rng);
  }
}

}  // namespace cml::testing
