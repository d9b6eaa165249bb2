// Reading the reference files of tests/data (JSON written by the scripts in scripts/).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace cml::testing {

// tests/data/<relative>, parsed; a test failure when it cannot be opened.
inline nlohmann::json ReadReference(const std::string& relative) {
  const std::string file = std::string(CML_TEST_DATA_DIR) + "/" + relative;
  std::ifstream in(file);
  EXPECT_TRUE(in.good()) << "cannot open " << file;
  return nlohmann::json::parse(in);
}

// A JSON array of numbers as a vector.
inline Eigen::VectorXd ToVector(const nlohmann::json& values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) v(i) = values[i].get<double>();
  return v;
}

// A JSON array of rows (arrays of numbers of one length) as a matrix.
inline Eigen::MatrixXd ToMatrix(const nlohmann::json& rows) {
  const auto n = static_cast<Eigen::Index>(rows.size());
  const auto k = n > 0 ? static_cast<Eigen::Index>(rows[0].size()) : 0;
  Eigen::MatrixXd m(n, k);
  for (Eigen::Index i = 0; i < n; ++i) m.row(i) = ToVector(rows[i]).transpose();
  return m;
}

}  // namespace cml::testing
