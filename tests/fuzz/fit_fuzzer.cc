// Fuzzes the fit on small numeric tables decoded from the bytes: a few inputs and outputs,
// degree 1 to 3, the lasso with any criterion or ridge (any number of rows), standardized
// or not, next or delta targets, columns on
// scales from 1e-12 to 1e12, duplicated and collinear columns. ModelBuilder::Fit must
// return a model with finite numbers (which saves and loads again) or throw cml::Error.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "cml/error.h"
#include "cml/fit.h"
#include "cml/io/model_json.h"
#include "fuzz_util.h"

namespace {

// Reads bytes in order; past the end it yields zeros.
class ByteReader {
 public:
  ByteReader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t Next() { return pos_ < size_ ? data_[pos_++] : 0; }
  std::size_t remaining() const { return size_ - std::min(pos_, size_); }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

// How one column of the table is made: its own values on a scale, or a multiple of an
// earlier column (duplicates and collinear columns).
struct ColumnRecipe {
  double scale = 1.0;
  int copy_of = -1;
  double factor = 1.0;
};

ColumnRecipe DecodeRecipe(ByteReader& bytes, int column) {
  ColumnRecipe r;
  const std::uint8_t b = bytes.Next();
  r.scale = std::pow(10.0, static_cast<int>(b % 25) - 12);
  if (column > 0 && (b & 0x80)) {
    r.copy_of = (b >> 5) % column;
    r.factor = static_cast<double>(static_cast<std::int8_t>(bytes.Next()) | 1) / 8.0;
  }
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ByteReader bytes(data, size);

  // The problem's shape and options.
  const std::uint8_t shape = bytes.Next();
  const int n_inputs = 1 + shape % 4;
  const int n_outputs = 1 + (shape >> 2) % 2;
  cml::FitOptions options;
  options.degree = 1 + (shape >> 3) % 3;
  options.standardize = ((shape >> 5) & 1) == 0;
  options.target_mode = (shape >> 6) & 1 ? cml::TargetMode::kDelta : cml::TargetMode::kNext;
  options.method = (shape >> 7) & 1 ? cml::FitMethod::kRidge : cml::FitMethod::kLasso;
  const std::uint8_t more = bytes.Next();
  options.criterion = static_cast<cml::Criterion>(more % 5);
  int n_state = 1 + (more / 5) % n_inputs;
  if (options.target_mode == cml::TargetMode::kDelta) n_state = std::max(n_state, n_outputs);
  n_state = std::min(n_state, n_inputs);
  const int n_targets =
      options.target_mode == cml::TargetMode::kDelta ? std::min(n_outputs, n_state) : n_outputs;

  std::vector<std::string> state, action, targets;
  for (int j = 0; j < n_inputs; ++j)
    (j < n_state ? state : action).push_back("z" + std::to_string(j));
  for (int i = 0; i < n_targets; ++i) {
    targets.push_back(options.target_mode == cml::TargetMode::kDelta ? state[i]
                                                                     : "y" + std::to_string(i));
  }

  // Column recipes, then the rows: one signed byte per value, times the column's scale.
  const int n_columns = n_inputs + n_targets;
  std::vector<ColumnRecipe> recipes;
  for (int c = 0; c < n_columns; ++c) recipes.push_back(DecodeRecipe(bytes, c));
  constexpr std::size_t kMaxRows = 200;
  const std::size_t rows =
      std::min(kMaxRows, bytes.remaining() / static_cast<std::size_t>(n_columns));
  Eigen::MatrixXd table(static_cast<Eigen::Index>(rows), n_columns);
  for (Eigen::Index r = 0; r < table.rows(); ++r) {
    for (int c = 0; c < n_columns; ++c) {
      const ColumnRecipe& rc = recipes[c];
      const double own = static_cast<std::int8_t>(bytes.Next()) * rc.scale;
      table(r, c) = rc.copy_of >= 0 ? rc.factor * table(r, rc.copy_of) : own;
    }
  }

  // Bad shapes and too few rows are clear errors; nothing else may go wrong.
  std::optional<cml::ModelBuilder> builder;
  std::optional<cml::FeatureModel> model;
  cml::FitSummary fit;
  try {
    builder.emplace(state, action, targets, options);
    builder->AddRows(table.leftCols(n_inputs), table.rightCols(n_targets));
    model.emplace(builder->Fit(&fit));
  } catch (const cml::Error&) {
    return 0;
  }

  // Every number of the model is finite.
  cml::fuzz::Check(model->W().allFinite() && model->b().allFinite(), "non-finite coefficients");
  cml::fuzz::Check(model->noise_covariance().allFinite(), "non-finite noise covariance");
  for (const cml::OutputFit& out : fit.outputs) {
    cml::fuzz::Check(std::isfinite(out.rss) && out.rss >= 0.0, "RSS not finite and >= 0");
    cml::fuzz::Check(std::isfinite(out.r2), "non-finite R^2");
    cml::fuzz::Check(std::isfinite(out.alpha), "non-finite alpha");
    if (options.method == cml::FitMethod::kRidge) {
      cml::fuzz::Check(std::isfinite(out.df) && out.df >= 0.0, "ridge df not finite and >= 0");
      cml::fuzz::Check(std::isfinite(out.criterion_value), "non-finite GCV");
    }
  }

  // A fitted model always saves and loads again.
  try {
    cml::io::ModelFromJson(cml::io::ModelToJson(*model, &fit), "fitted.json");
  } catch (const cml::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    cml::fuzz::Check(false, "a fitted model does not load again");
  }

  // The whole path of the first target, in original units, is finite too (the target may
  // be a constant state variable: a clear error).
  try {
    const cml::OutputPath path = builder->Path(0);
    for (std::size_t m = 0; m < path.path.knots.size(); ++m) {
      cml::fuzz::Check(path.path.knots[m].coefficients.allFinite(), "non-finite path coefficients");
      cml::fuzz::Check(std::isfinite(path.intercepts[m]), "non-finite path intercept");
    }
  } catch (const cml::Error&) {
  }
  return 0;
}
