#include "cml/lwpr.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <string>

#include "cml/error.h"

namespace cml {
namespace {

// Fields activated at most this much are not updated by a sample (the reference's 0.001).
constexpr double kMinUpdateActivation = 0.001;

// A number for a message, in the general format (to_string's six decimals hide 1e-9).
std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// Throws "name: expected a number in (lo, hi], got v" unless v is in the interval (open or
// closed at each end; hi = infinity: no upper bound, "expected a number > lo").
void CheckIn(double v, double lo, double hi, bool lo_open, bool hi_open, const char* name) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (ok) return;
  const std::string range = std::isinf(hi) ? std::string(lo_open ? "> " : ">= ") + Num(lo)
                                           : std::string("in ") + (lo_open ? "(" : "[") + Num(lo) +
                                                 ", " + Num(hi) + (hi_open ? ")" : "]");
  throw Error(std::string(name) + ": expected a number " + range + ", got " + Num(v));
}

// A 1x1 matrix stands for a multiple of the identity (init_D) or a constant (init_alpha).
Eigen::MatrixXd Expand(const Eigen::MatrixXd& m, int n, bool identity) {
  if (m.rows() != 1 || m.cols() != 1) return m;
  return identity ? Eigen::MatrixXd(m(0, 0) * Eigen::MatrixXd::Identity(n, n))
                  : Eigen::MatrixXd(Eigen::MatrixXd::Constant(n, n, m(0, 0)));
}

bool IsSquare(const Eigen::MatrixXd& m, int n) {
  return (m.rows() == 1 && m.cols() == 1) || (m.rows() == n && m.cols() == n);
}

std::string Shape(const Eigen::MatrixXd& m) {
  return std::to_string(m.rows()) + "x" + std::to_string(m.cols());
}

// The upper Cholesky factor M of a symmetric positive definite D = M^T M.
Eigen::MatrixXd UpperCholesky(const Eigen::MatrixXd& D) {
  const Eigen::LLT<Eigen::MatrixXd> llt(D);
  return llt.matrixU();
}

// D = M^T M for upper triangular (or diagonal) M, into D (n x n; for a diagonal M, D's
// off-diagonal zeros are kept).
void MetricFrom(const Eigen::MatrixXd& M, bool diagonal, Eigen::MatrixXd& D) {
  if (diagonal) {
    D.diagonal() = M.diagonal().array().square().matrix();
  } else {
    D.noalias() = M.transpose() * M;
  }
}

// The activation exp(-dx^T D dx / 2) of a field centred at c, with dx = x - c and D dx.
double Activation(const Eigen::MatrixXd& D, bool diagonal, const Eigen::VectorXd& x,
                  const Eigen::VectorXd& c, Eigen::VectorXd& dx, Eigen::VectorXd& Dx) {
  dx = x - c;
  if (diagonal) {
    Dx = D.diagonal().cwiseProduct(dx);
  } else {
    Dx.noalias() = D * dx;
  }
  return std::exp(-0.5 * dx.dot(Dx));
}

std::string FieldPath(int output, int k) {
  return "outputs[" + std::to_string(output) + "].receptive_fields[" + std::to_string(k) + "]";
}

}  // namespace

void LwprOptions::Validate(int num_inputs, int num_outputs) const {
  const int n = num_inputs;
  if (n < 1 || num_outputs < 1) {
    throw Error("lwpr: expected at least one input and one output, got " + std::to_string(n) +
                " and " + std::to_string(num_outputs));
  }
  // init_D: symmetric positive definite, diagonal with diag_only.
  if (!IsSquare(init_D, n)) {
    throw Error("init_D: expected 1x1 or " + std::to_string(n) + "x" + std::to_string(n) +
                ", got " + Shape(init_D));
  }
  const Eigen::MatrixXd D = Expand(init_D, n, true);
  if (!D.allFinite()) throw Error("init_D: expected finite numbers");
  if (!D.isApprox(D.transpose(), 1e-12)) throw Error("init_D: expected a symmetric matrix");
  if (diag_only && !D.isDiagonal(0.0)) {
    throw Error("init_D: expected a diagonal matrix with diag_only (or set diag_only=0)");
  }
  if (Eigen::LLT<Eigen::MatrixXd>(D).info() != Eigen::Success) {
    throw Error("init_D: expected a positive definite matrix");
  }
  if (!IsSquare(init_alpha, n)) {
    throw Error("init_alpha: expected 1x1 or " + std::to_string(n) + "x" + std::to_string(n) +
                ", got " + Shape(init_alpha));
  }
  // Only the upper triangle of the rates is used (a saved model keeps zeros below it).
  const Eigen::MatrixXd alpha = Expand(init_alpha, n, false);
  for (int m = 0; m < n; ++m) {
    for (int r = 0; r <= m; ++r) {
      if (!(std::isfinite(alpha(r, m)) && alpha(r, m) > 0)) {
        throw Error("init_alpha: expected positive numbers on and above the diagonal");
      }
    }
  }
  CheckIn(penalty, 0, std::numeric_limits<double>::infinity(), false, true, "penalty");
  CheckIn(w_gen, 0, 1, true, true, "w_gen");
  CheckIn(w_prune, w_gen, 1, true, false, "w_prune (above w_gen)");
  CheckIn(init_lambda, 0, 1, true, false, "init_lambda");
  CheckIn(final_lambda, 0, 1, true, false, "final_lambda");
  CheckIn(tau_lambda, 0, 1, false, false, "tau_lambda");
  CheckIn(init_S2, 0, std::numeric_limits<double>::infinity(), true, true, "init_S2");
  CheckIn(add_threshold, 0, 1, true, false, "add_threshold");
  CheckIn(meta_rate, 0, std::numeric_limits<double>::infinity(), true, true, "meta_rate");
  CheckIn(cutoff, 0, 1, false, true, "cutoff");
  if (max_fields < 1) {
    throw Error("max_fields: expected at least 1, got " + std::to_string(max_fields));
  }
  const auto check_norm = [](const Eigen::VectorXd& v, int size, const char* name) {
    if (v.size() != 0 && v.size() != size) {
      throw Error(std::string(name) + ": expected " + std::to_string(size) + " numbers, got " +
                  std::to_string(v.size()));
    }
    if (!v.allFinite() || (v.array() <= 0).any()) {
      throw Error(std::string(name) + ": expected positive numbers");
    }
  };
  check_norm(norm_in, n, "norm_in");
  check_norm(norm_out, num_outputs, "norm_out");
}

Lwpr::Scratch::Scratch(int n)
    : x(n),
      dx(n),
      Dx(n),
      xmz(n),
      s(n),
      e_cv(n),
      t(n),
      Ps(n),
      Pse(n),
      Mdx(n),
      xres(n, n),
      dwdM(n, n),
      dJdM(n, n),
      ddwdMdM(n, n),
      ddJ2dMdM(n, n),
      MD(n, n),
      ok(n) {}

Lwpr::Lwpr(int num_inputs, int num_outputs, LwprOptions options)
    : num_inputs_(num_inputs), options_(std::move(options)), scratch_(std::max(num_inputs, 1)) {
  options_.Validate(num_inputs, num_outputs);
  // Sizes filled in, alpha's lower triangle cleared: the options as a model file keeps them.
  const int n = num_inputs;
  options_.init_D = Expand(options_.init_D, n, true);
  options_.init_alpha = Expand(options_.init_alpha, n, false);
  options_.init_alpha.triangularView<Eigen::StrictlyLower>().setZero();
  if (options_.norm_in.size() == 0) options_.norm_in = Eigen::VectorXd::Ones(n);
  if (options_.norm_out.size() == 0) options_.norm_out = Eigen::VectorXd::Ones(num_outputs);
  init_M_ = UpperCholesky(options_.init_D);
  fields_.resize(num_outputs);
  pruned_.assign(num_outputs, 0);
  refused_.assign(num_outputs, 0);
}

Lwpr::Lwpr(int num_inputs, LwprOptions options, std::vector<std::vector<LwprReceptiveField>> fields)
    : Lwpr(num_inputs, static_cast<int>(fields.size()), std::move(options)) {
  const int n = num_inputs;
  for (int i = 0; i < num_outputs(); ++i) {
    for (int k = 0; k < static_cast<int>(fields[i].size()); ++k) {
      LwprReceptiveField& rf = fields[i][k];
      const std::string at = FieldPath(i, k);
      const int R = rf.num_projections();
      if (R < 1 || R > n) {
        throw Error(at + ".projections: expected 1 to " + std::to_string(n) + ", got " +
                    std::to_string(R));
      }
      // Sizes of every part, then finiteness of all of it.
      const auto size = [&](const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols,
                            const char* name) {
        if (m.rows() != rows || m.cols() != cols) {
          throw Error(at + "." + name + ": expected " + std::to_string(rows) + "x" +
                      std::to_string(cols) + ", got " + Shape(m));
        }
        if (!m.allFinite()) throw Error(at + "." + name + ": expected finite numbers");
      };
      size(rf.c, n, 1, "center");
      size(rf.M, n, n, "M");
      size(rf.alpha, n, n, "alpha");
      size(rf.b, n, n, "b");
      size(rf.h, n, n, "h");
      size(rf.mean_x, n, 1, "mean_x");
      if (!std::isfinite(rf.beta0) || !std::isfinite(rf.sum_e2) || !std::isfinite(rf.SSp)) {
        throw Error(at + ": beta0, sum_e2 and SSp must be finite");
      }
      size(rf.U, n, R, "U");
      size(rf.P, n, R, "P");
      size(rf.SXresYres, n, R, "SXresYres");
      size(rf.SSXres, n, R, "SSXres");
      size(rf.SSs2, R, 1, "SSs2");
      size(rf.SSYres, R, 1, "SSYres");
      size(rf.H, R, 1, "H");
      size(rf.r, R, 1, "r");
      size(rf.sum_w, R, 1, "sum_w");
      size(rf.sum_e_cv2, R, 1, "sum_e_cv2");
      size(rf.n_data, R, 1, "n_data");
      size(rf.lambda, R, 1, "lambda");
      // The metric's factor, and the statistics that divide.
      if (!rf.M.triangularView<Eigen::StrictlyLower>().toDenseMatrix().isZero(0.0)) {
        throw Error(at + ".M: expected an upper triangular matrix");
      }
      if (options_.diag_only && !rf.M.isDiagonal(0.0)) {
        throw Error(at + ".M: expected a diagonal matrix with diag_only");
      }
      if ((rf.SSs2.array() <= 0).any() || (rf.sum_w.array() <= 0).any()) {
        throw Error(at + ": SSs2 and sum_w must be positive");
      }
      if ((rf.lambda.array() <= 0).any() || (rf.lambda.array() > 1).any() ||
          (rf.n_data.array() < 0).any()) {
        throw Error(at + ": lambda must be in (0, 1] and n_data >= 0");
      }
      rf.D = Eigen::MatrixXd::Zero(n, n);
      MetricFrom(rf.M, options_.diag_only, rf.D);
      if (!rf.D.allFinite()) throw Error(at + ".M: too large (D = M^T M overflows)");
    }
  }
  fields_ = std::move(fields);
}

int Lwpr::num_fields() const {
  int count = 0;
  for (const auto& f : fields_) count += static_cast<int>(f.size());
  return count;
}

void Lwpr::Update(const Eigen::Ref<const Eigen::VectorXd>& x,
                  const Eigen::Ref<const Eigen::VectorXd>& y) {
  if (x.size() != num_inputs_ || y.size() != num_outputs()) {
    throw Error("lwpr update: expected " + std::to_string(num_inputs_) + " inputs and " +
                std::to_string(num_outputs()) + " targets, got " + std::to_string(x.size()) +
                " and " + std::to_string(y.size()));
  }
  if (!x.allFinite() || !y.allFinite()) {
    throw Error("lwpr update: inputs and targets must be finite");
  }
  scratch_.x = x.cwiseQuotient(options_.norm_in);
  for (int i = 0; i < num_outputs(); ++i) UpdateOutput(i, scratch_.x, y[i] / options_.norm_out[i]);
}

LwprFitSummary Lwpr::Fit(const Eigen::Ref<const Eigen::MatrixXd>& X,
                         const Eigen::Ref<const Eigen::MatrixXd>& Y, int epochs,
                         std::uint64_t seed) {
  // Everything checked before the first update.
  const Eigen::Index N = X.rows();
  if (X.cols() != num_inputs_ || Y.cols() != num_outputs() || Y.rows() != N || N < 1) {
    throw Error("lwpr fit: expected N x " + std::to_string(num_inputs_) + " inputs and N x " +
                std::to_string(num_outputs()) + " targets with N >= 1, got " +
                std::to_string(X.rows()) + "x" + std::to_string(X.cols()) + " and " +
                std::to_string(Y.rows()) + "x" + std::to_string(Y.cols()));
  }
  if (epochs < 1) throw Error("epochs: expected at least 1, got " + std::to_string(epochs));
  if (!X.allFinite() || !Y.allFinite()) {
    throw Error("lwpr fit: inputs and targets must be finite");
  }
  LwprFitSummary summary;
  const std::vector<int> pruned_before = pruned_;
  const std::vector<long> refused_before = refused_;
  // The targets' variances, for the training nMSE.
  const Eigen::RowVectorXd mean = Y.colwise().mean();
  const Eigen::RowVectorXd var =
      ((Y.rowwise() - mean).array().square().colwise().sum() / static_cast<double>(N)).matrix();

  // Fisher-Yates with the 64-bit Mersenne twister: the same order on every platform.
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Index> order(N);
  std::iota(order.begin(), order.end(), 0);
  Eigen::VectorXd sse(num_outputs());
  for (int epoch = 0; epoch < epochs; ++epoch) {
    for (Eigen::Index t = N - 1; t > 0; --t) {
      std::swap(order[t], order[rng() % static_cast<std::uint64_t>(t + 1)]);
    }
    sse.setZero();
    for (const Eigen::Index row : order) {
      scratch_.x = X.row(row).transpose().cwiseQuotient(options_.norm_in);
      for (int i = 0; i < num_outputs(); ++i) {
        const double norm = options_.norm_out[i];
        const double yp = norm * UpdateOutput(i, scratch_.x, Y(row, i) / norm);
        sse[i] += (Y(row, i) - yp) * (Y(row, i) - yp);
      }
    }
    double nmse = 0.0;
    for (int i = 0; i < num_outputs(); ++i) {
      nmse += var[i] > 0 ? sse[i] / static_cast<double>(N) / var[i] : 0.0;
    }
    summary.train_nmse.push_back(nmse / num_outputs());
    summary.updates += N;
  }
  for (int i = 0; i < num_outputs(); ++i) {
    summary.fields.push_back(static_cast<int>(fields_[i].size()));
    summary.pruned.push_back(pruned_[i] - pruned_before[i]);
    summary.refused.push_back(refused_[i] - refused_before[i]);
  }
  return summary;
}

double Lwpr::UpdateOutput(int i, const Eigen::VectorXd& x, double y) {
  std::vector<LwprReceptiveField>& rfs = fields_[i];
  Scratch& ws = scratch_;
  double w_max = 0.0, w_sec = 0.0;
  int k_max = -1, k_sec = -1;
  double sum_wy = 0.0, sum_w = 0.0;
  for (int k = 0; k < static_cast<int>(rfs.size()); ++k) {
    LwprReceptiveField& rf = rfs[k];
    // Activation, and the two most active fields.
    const double w = Activation(rf.D, options_.diag_only, x, rf.c, ws.dx, ws.Dx);
    if (w > w_sec) {
      if (w > w_max) {
        w_sec = w_max;
        k_sec = k_max;
        w_max = w;
        k_max = k;
      } else {
        w_sec = w;
        k_sec = k;
      }
    }
    if (w <= kMinUpdateActivation) continue;

    // Means, the local PLS regression, then the field's shape.
    const double ymz = UpdateMeans(rf, x, y, w);
    const Regression reg = UpdateRegression(rf, ymz, w);
    if (rf.trustworthy) {
      sum_wy += w * reg.prediction;
      sum_w += w;
    }
    if (options_.update_D) UpdateDistanceMetric(rf, w, reg.e_cv, reg.e, x);
    MaybeAddProjection(rf);

    // Counts, and forgetting annealed towards final_lambda.
    const double tau = options_.tau_lambda;
    for (int j = 0; j < rf.num_projections(); ++j) {
      rf.n_data[j] = rf.n_data[j] * rf.lambda[j] + 1.0;
      rf.lambda[j] = tau * rf.lambda[j] + options_.final_lambda * (1.0 - tau);
    }
  }

  // A new field where none is active enough, like the most active one when that one is
  // reliable and not too far; else one of two fields that overlap too much goes.
  if (w_max <= options_.w_gen && num_fields() >= options_.max_fields) {
    ++refused_[i];
  } else if (w_max <= options_.w_gen) {
    const bool like = k_max >= 0 && w_max > 0.1 * options_.w_gen && rfs[k_max].trustworthy;
    LwprReceptiveField rf = NewField(x, y, like ? &rfs[k_max] : nullptr);
    rfs.push_back(std::move(rf));
  } else if (w_sec > options_.w_prune) {
    // The field with the larger metric (the documentation's rule), or with prune_wider
    // the one with the smaller (the reference code's).
    const bool max_larger = rfs[k_max].D.trace() > rfs[k_sec].D.trace();
    const int drop = max_larger != options_.prune_wider ? k_max : k_sec;
    rfs.erase(rfs.begin() + drop);
    ++pruned_[i];
  }
  return sum_w > 0.0 ? sum_wy / sum_w : 0.0;
}

double Lwpr::UpdateMeans(LwprReceptiveField& rf, const Eigen::VectorXd& x, double y, double w) {
  // Discounted weighted means of x and y (y's is the intercept); x - mean into xmz.
  const double swl = rf.sum_w[0] * rf.lambda[0];
  const double inv = 1.0 / (swl + w);
  rf.mean_x = (swl * rf.mean_x + w * x) * inv;
  scratch_.xmz = x - rf.mean_x;
  rf.beta0 = (swl * rf.beta0 + w * y) * inv;
  return y - rf.beta0;
}

Lwpr::Regression Lwpr::UpdateRegression(LwprReceptiveField& rf, double y, double w) {
  Scratch& ws = scratch_;
  const int n = num_inputs_;
  const int R = rf.num_projections();

  // Projections with the current directions: s_j = u_j^T z_j, z_{j+1} = z_j - p_j s_j.
  ws.xres.col(0) = ws.xmz;
  for (int j = 0; j < R; ++j) {
    ws.s[j] = rf.U.col(j).dot(ws.xres.col(j));
    if (j + 1 < R) ws.xres.col(j + 1) = ws.xres.col(j) - rf.P.col(j) * ws.s[j];
  }
  // Leave-one-out errors of the cumulative predictions; each projection regresses the
  // residual of the ones before it (t_1 = y, t_{j+1} = e_cv,j).
  double yres = 0.0;
  for (int j = 0; j < R; ++j) {
    yres += rf.beta[j] * ws.s[j];
    rf.sum_w[j] = rf.sum_w[j] * rf.lambda[j] + w;
    ws.e_cv[j] = y - yres;
    ws.t[j] = j == 0 ? y : ws.e_cv[j - 1];
  }
  // Discounted sufficient statistics, then directions, slopes and input reductions.
  double ws2_SSs2 = 0.0;
  for (int j = 0; j < R; ++j) {
    const double lambda = rf.lambda[j];
    const double lambda_slow = 0.9 + 0.1 * lambda;
    rf.SXresYres.col(j) = lambda_slow * rf.SXresYres.col(j) + (w * ws.t[j]) * ws.xres.col(j);
    const double norm2 = rf.SXresYres.col(j).squaredNorm();
    if (norm2 > 1e-24) rf.U.col(j) = rf.SXresYres.col(j) / std::sqrt(norm2);
    const double wsj = w * ws.s[j];
    rf.SSs2[j] = lambda * rf.SSs2[j] + ws.s[j] * wsj;
    rf.SSYres[j] = lambda * rf.SSYres[j] + ws.t[j] * wsj;
    rf.SSXres.col(j) = lambda * rf.SSXres.col(j) + wsj * ws.xres.col(j);
    rf.beta[j] = rf.SSYres[j] / rf.SSs2[j];
    rf.P.col(j) = rf.SSXres.col(j) / rf.SSs2[j];
    ws2_SSs2 += wsj * wsj / rf.SSs2[j];
  }
  rf.SSp = rf.lambda[R - 1] * rf.SSp + ws2_SSs2;

  // Projections with the new directions; the last one counts once it has seen 2 n samples.
  ws.xres.col(0) = ws.xmz;
  for (int j = 0; j < R; ++j) {
    ws.s[j] = rf.U.col(j).dot(ws.xres.col(0));
    ws.xres.col(0) -= rf.P.col(j) * ws.s[j];
  }
  const int used = rf.n_data[R - 1] > 2.0 * n ? R : R - 1;
  double prediction = 0.0;
  for (int j = 0; j < used; ++j) prediction += rf.beta[j] * ws.s[j];
  const double e_cv = ws.e_cv[std::max(used, 1) - 1];
  const double e = y - prediction;

  // Error sums once the field has seen enough data for its forgetting rate.
  if (rf.n_data[0] * (1.0 - rf.lambda[0]) > 0.1) {
    rf.sum_e2 = rf.sum_e2 * rf.lambda[R - 1] + w * e * e;
    for (int j = 0; j < R; ++j) {
      rf.sum_e_cv2[j] = rf.sum_e_cv2[j] * rf.lambda[j] + w * ws.e_cv[j] * ws.e_cv[j];
    }
  }
  if (rf.n_data[0] > 2.0 * n) rf.trustworthy = true;
  return {prediction + rf.beta0, e_cv, e};
}

void Lwpr::UpdateDistanceMetric(LwprReceptiveField& rf, double w, double e_cv, double e,
                                const Eigen::VectorXd& x) {
  Scratch& ws = scratch_;
  const int n = num_inputs_;
  const int R = rf.num_projections();
  const bool diag = options_.diag_only;
  const bool meta = options_.meta;

  // Projections with enough data for their gradient terms; none: no step.
  for (int j = 0; j < R; ++j) ws.ok[j] = rf.n_data[j] * (1.0 - rf.lambda[0]) > 0.1 ? 1 : 0;
  if (!ws.ok[0]) return;

  // The leave-one-out cost J1 = (1/W) sum w e_cv^2 / (1 - h)^2 and its derivative in w,
  // from the memory traces H and r (h = w s^T P s, W = sum w, E its error sum).
  const double e2 = e * e, e_cv2 = e_cv * e_cv;
  double h = 0.0;
  for (int j = 0; j < R; ++j) {
    if (ws.ok[j]) h += ws.s[j] * ws.s[j] / rf.SSs2[j];
  }
  h *= w;
  const double W = rf.sum_w[0];
  const double E =
      R == 1 ? rf.sum_e_cv2[0] : rf.sum_e_cv2[rf.n_data[R - 1] > 2.0 * n ? R - 1 : R - 2];
  // The transient multiplier damps steps while the fit error is small next to the
  // leave-one-out error (a young field).
  double tm = rf.sum_e2 / (E + 1e-10);
  tm = std::min(1.0, tm * tm * tm * tm);
  double dJ1dw = -E / W + e_cv2;
  for (int j = 0; j < R; ++j) {
    ws.Ps[j] = ws.ok[j] ? ws.s[j] / rf.SSs2[j] : 0.0;
    ws.Pse[j] = e * ws.Ps[j];
    dJ1dw -= 2.0 * ws.Pse[j] * rf.H[j] + 2.0 * ws.Ps[j] * ws.Ps[j] * rf.r[j];
  }
  dJ1dw /= W;
  const double wW = w / W;

  // Derivatives in M's elements (n <= m) of w (through q = |M dx|^2) and of the penalty
  // J2 = (gamma / n_in) sum D_ij^2: dq/dM_nm = 2 (M dx)_n dx_m, dJ2/dM_nm = 4 gamma' (M D)_nm.
  const double gamma = options_.penalty / n;
  const double dwdq = -0.5 * w, ddwdqdq = 0.25 * w;
  ws.dx = x - rf.c;
  if (diag) {
    ws.Mdx = rf.M.diagonal().cwiseProduct(ws.dx);
  } else {
    ws.Mdx.noalias() = rf.M.triangularView<Eigen::Upper>() * ws.dx;
    ws.MD.noalias() = rf.M.triangularView<Eigen::Upper>() * rf.D;
  }
  double maxM = 0.0;
  for (int m = 0; m < n; ++m) {
    for (int r = diag ? m : 0; r <= m; ++r) {
      const double dqdM = 2.0 * ws.Mdx[r] * ws.dx[m];
      ws.dwdM(r, m) = dwdq * dqdM;
      const double MD = diag ? rf.M(m, m) * rf.D(m, m) : ws.MD(r, m);
      ws.dJdM(r, m) = wW * 4.0 * gamma * MD + dJ1dw * ws.dwdM(r, m);
      if (meta) {
        ws.ddwdMdM(r, m) = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * ws.dx[m] * ws.dx[m];
        // d^2 J2 / dM_nm^2 = 4 gamma' (D_mm + M_nm^2 + sum_i M_ni^2)
        const double row2 = rf.M.row(r).tail(n - r).squaredNorm();
        ws.ddJ2dMdM(r, m) = 4.0 * gamma * (rf.D(m, m) + rf.M(r, m) * rf.M(r, m) + row2);
      }
      maxM = std::max(maxM, std::abs(rf.M(r, m)));
    }
  }

  // Meta learning (IDBD, Sutton 1992): per-element log rates b follow the correlation of
  // successive gradients through the memory terms h, with the reference's limits.
  if (meta) {
    double sPse = 0.0;
    for (int j = 0; j < R; ++j) sPse += ws.s[j] * ws.Pse[j];
    double ddJ1dwdw = 2.0 * (e2 * h / w - e_cv2 / W) + E / (W * W);
    for (int j = 0; j < R; ++j) ddJ1dwdw += 4.0 * (ws.Pse[j] / W + ws.Ps[j] * sPse) * rf.H[j];
    ddJ1dwdw /= W;
    for (int m = 0; m < n; ++m) {
      for (int r = diag ? m : 0; r <= m; ++r) {
        const double dwdM = ws.dwdM(r, m);
        const double ddJdMdM =
            wW * ws.ddJ2dMdM(r, m) + ws.ddwdMdM(r, m) * dJ1dw + dwdM * dwdM * ddJ1dwdw;
        const double step =
            std::clamp(options_.meta_rate * tm * ws.dJdM(r, m) * rf.h(r, m), -0.1, 0.1);
        rf.b(r, m) = std::clamp(rf.b(r, m) - step, -10.0, 10.0);
        rf.alpha(r, m) = std::exp(rf.b(r, m));
        const double decay = std::max(0.0, 1.0 - rf.alpha(r, m) * ddJdMdM * tm);
        rf.h(r, m) = rf.h(r, m) * decay - rf.alpha(r, m) * tm * ws.dJdM(r, m);
      }
    }
  }

  // The gradient step, with the safety rule: a step beyond a tenth of the largest |M| is
  // not taken, and that element's rate is halved (a signed test, as the reference's).
  for (int m = 0; m < n; ++m) {
    for (int r = diag ? m : 0; r <= m; ++r) {
      const double delta = rf.alpha(r, m) * tm * ws.dJdM(r, m);
      if (delta > 0.1 * maxM) {
        rf.alpha(r, m) *= 0.5;
      } else {
        rf.M(r, m) -= delta;
      }
    }
  }
  MetricFrom(rf.M, options_.diag_only, rf.D);

  // Memory traces of the leave-one-out gradient, for the projections with enough data.
  for (int j = 0; j < R; ++j) {
    if (!ws.ok[j]) continue;
    rf.H[j] = rf.lambda[j] * rf.H[j] + (w / (1.0 - h)) * ws.s[j] * e_cv * tm;
    rf.r[j] = rf.lambda[j] * rf.r[j] + (w * w * e_cv2 / (1.0 - h)) * ws.s[j] * ws.s[j] * tm;
  }
}

void Lwpr::MaybeAddProjection(LwprReceptiveField& rf) const {
  const int n = num_inputs_;
  const int R = rf.num_projections();
  if (R >= n) return;
  // Another projection when the last one lowered the leave-one-out error enough, on
  // enough data.
  const double mse = rf.sum_e_cv2[R - 1] / rf.sum_w[R - 1] + 1e-10;
  const double mse_before = rf.sum_e_cv2[R - 2] / rf.sum_w[R - 2] + 1e-10;
  if (!(mse < options_.add_threshold * mse_before && rf.n_data[R - 1] > 0.99 * rf.n_data[0] &&
        rf.n_data[R - 1] * (1.0 - rf.lambda[R - 1]) > 0.5)) {
    return;
  }
  const auto grow = [R](Eigen::VectorXd& v, double value) {
    v.conservativeResize(R + 1);
    v[R] = value;
  };
  const auto grow_cols = [R, n](Eigen::MatrixXd& m, bool unit) {
    m.conservativeResize(n, R + 1);
    m.col(R).setZero();
    if (unit) m(R, R) = 1.0;
  };
  grow_cols(rf.U, true);
  grow_cols(rf.P, true);
  grow_cols(rf.SXresYres, false);
  grow_cols(rf.SSXres, false);
  grow(rf.beta, 0.0);
  grow(rf.SSs2, options_.init_S2);
  grow(rf.SSYres, 0.0);
  grow(rf.H, 0.0);
  grow(rf.r, 0.0);
  grow(rf.sum_w, 1e-10);
  grow(rf.sum_e_cv2, 0.0);
  grow(rf.n_data, 0.0);
  grow(rf.lambda, options_.init_lambda);
  rf.SSp = 0.0;
}

LwprReceptiveField Lwpr::NewField(const Eigen::VectorXd& x, double y,
                                  const LwprReceptiveField* like) const {
  const int n = num_inputs_;
  // Two projections to start with (one for one input), or as many as the field it is like.
  const int R = like != nullptr ? like->num_projections() : std::min(2, n);
  LwprReceptiveField rf;
  rf.c = x;
  rf.M = like != nullptr ? like->M : init_M_;
  rf.D = Eigen::MatrixXd::Zero(n, n);
  MetricFrom(rf.M, options_.diag_only, rf.D);
  rf.alpha = like != nullptr ? like->alpha : options_.init_alpha;
  rf.b = (rf.alpha.array() + 1e-10).log().matrix();
  rf.b.triangularView<Eigen::StrictlyLower>().setZero();
  rf.h = Eigen::MatrixXd::Zero(n, n);
  rf.beta0 = y;
  rf.mean_x = Eigen::VectorXd::Zero(n);
  rf.U = Eigen::MatrixXd::Identity(n, R);
  rf.P = Eigen::MatrixXd::Identity(n, R);
  rf.beta = Eigen::VectorXd::Zero(R);
  rf.SXresYres = Eigen::MatrixXd::Zero(n, R);
  rf.SSs2 = Eigen::VectorXd::Constant(R, options_.init_S2);
  rf.SSYres = Eigen::VectorXd::Zero(R);
  rf.SSXres = Eigen::MatrixXd::Zero(n, R);
  rf.H = Eigen::VectorXd::Zero(R);
  rf.r = Eigen::VectorXd::Zero(R);
  rf.sum_w = Eigen::VectorXd::Constant(R, 1e-10);
  rf.sum_e_cv2 = Eigen::VectorXd::Zero(R);
  rf.n_data = Eigen::VectorXd::Constant(R, 1e-10);
  rf.lambda = Eigen::VectorXd::Constant(R, options_.init_lambda);
  return rf;
}

// ---------------------------------------------------------------------------------------
// LwprModel

struct LwprModel::Workspace final : ModelWorkspace {
  Workspace(const LwprModel& model, int max_projections)
      : ModelWorkspace(model),
        x(model.num_inputs()),
        dx(model.num_inputs()),
        Dx(model.num_inputs()),
        xu(model.num_inputs()),
        grad(model.num_inputs()),
        sum_dw(model.num_inputs()),
        s(max_projections),
        J(model.num_outputs(), model.num_inputs()) {}
  Eigen::VectorXd x, dx, Dx, xu, grad, sum_dw;  // (n_z)
  Eigen::VectorXd s;                            // (largest R)
  Eigen::MatrixXd J;                            // (n_y x n_z)
};

LwprModel::LwprModel(ModelDescription description, Lwpr lwpr)
    : ForwardModel(std::move(description)),
      lwpr_(std::move(lwpr)),
      diagonal_(lwpr_.options().diag_only) {
  if (lwpr_.num_inputs() != num_inputs() || lwpr_.num_outputs() != num_outputs()) {
    throw Error("lwpr model: the learner has " + std::to_string(lwpr_.num_inputs()) +
                " inputs and " + std::to_string(lwpr_.num_outputs()) +
                " outputs, the description " + std::to_string(num_inputs()) + " and " +
                std::to_string(num_outputs()));
  }
  // Each trustworthy field's local model in closed form: s_j = a_j^T (x - xbar) with
  // a_j = u_j - sum_{i<j} (u_j^T p_i) a_i, so the slope is sum_j beta_j a_j.
  const int n = num_inputs();
  fields_.resize(num_outputs());
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < num_outputs(); ++i) {
    const std::vector<LwprReceptiveField>& rfs = lwpr_.fields(i);
    for (int k = 0; k < static_cast<int>(rfs.size()); ++k) {
      const LwprReceptiveField& rf = rfs[k];
      if (!rf.trustworthy) continue;
      const int R = rf.num_projections();
      const int used = rf.n_data[R - 1] > 2.0 * n ? R : R - 1;
      Field f{rf.c, rf.mean_x, Eigen::VectorXd::Zero(n), rf.D, rf.beta0, 0.0, used, i, k};
      for (int j = 0; j < used; ++j) {
        A.col(j) = rf.U.col(j);
        for (int l = 0; l < j; ++l) A.col(j) -= rf.U.col(j).dot(rf.P.col(l)) * A.col(l);
        f.slope += rf.beta[j] * A.col(j);
      }
      const int last = std::max(used, 1) - 1;
      f.gamma = rf.sum_e_cv2[last] / (rf.sum_w[last] - rf.SSp);
      max_projections_ = std::max(max_projections_, used);
      fields_[i].push_back(std::move(f));
    }
  }
}

std::unique_ptr<ModelWorkspace> LwprModel::MakeWorkspace() const {
  return std::make_unique<Workspace>(*this, max_projections_);
}

void LwprModel::Normalize(const Eigen::Ref<const Eigen::VectorXd>& s,
                          const Eigen::Ref<const Eigen::VectorXd>& a, Workspace& ws) const {
  assert(ws.x.size() == num_inputs() && ws.J.rows() == num_outputs());
  const Eigen::VectorXd& norm_in = lwpr_.options().norm_in;
  ws.x.head(num_state()) = s.cwiseQuotient(norm_in.head(num_state()));
  ws.x.tail(num_action()) = a.cwiseQuotient(norm_in.tail(num_action()));
}

double LwprModel::Mixture(int i, Workspace& ws, bool jacobian) const {
  // yhat = sum w_k yhat_k / sum w_k; with dw_k/dx = -w_k D_k (x - c_k),
  // dyhat/dx = (sum (yhat_k dw_k + w_k slope_k) - yhat sum dw_k) / sum w_k.
  const double cutoff = lwpr_.options().cutoff;
  double sum_w = 0.0, sum_wy = 0.0;
  if (jacobian) {
    ws.grad.setZero();
    ws.sum_dw.setZero();
  }
  for (const Field& f : fields_[i]) {
    const double w = Activation(f.D, diagonal_, ws.x, f.c, ws.dx, ws.Dx);
    if (!(w > cutoff)) continue;
    const double y = f.beta0 + f.slope.dot(ws.x - f.mean_x);
    sum_w += w;
    sum_wy += w * y;
    if (jacobian) {
      ws.sum_dw -= w * ws.Dx;
      ws.grad += w * (f.slope - y * ws.Dx);
    }
  }
  if (sum_w <= 0.0) {
    if (jacobian) ws.grad.setZero();
    return 0.0;
  }
  const double yhat = sum_wy / sum_w;
  if (jacobian) ws.grad = (ws.grad - yhat * ws.sum_dw) / sum_w;
  return yhat;
}

void LwprModel::DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                          const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> y,
                          ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  Normalize(s, a, ws);
  const Eigen::VectorXd& norm_out = lwpr_.options().norm_out;
  for (int i = 0; i < num_outputs(); ++i) y[i] = norm_out[i] * Mixture(i, ws, false);
}

void LwprModel::FullJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                             const Eigen::Ref<const Eigen::VectorXd>& a, Workspace& ws) const {
  Normalize(s, a, ws);
  const Eigen::VectorXd& norm_in = lwpr_.options().norm_in;
  const Eigen::VectorXd& norm_out = lwpr_.options().norm_out;
  // Back to original units: dy/dz = norm_out * (dyhat/dx) / norm_in.
  for (int i = 0; i < num_outputs(); ++i) {
    Mixture(i, ws, true);
    ws.J.row(i) = norm_out[i] * ws.grad.cwiseQuotient(norm_in).transpose();
  }
}

void LwprModel::DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                                 const Eigen::Ref<const Eigen::VectorXd>& a,
                                 Eigen::Ref<Eigen::MatrixXd> J, ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  FullJacobian(s, a, ws);
  J = ws.J.rightCols(num_action());
}

void LwprModel::DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                                const Eigen::Ref<const Eigen::VectorXd>& a,
                                Eigen::Ref<Eigen::MatrixXd> J, ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  FullJacobian(s, a, ws);
  J = ws.J.leftCols(num_state());
}

LwprModel::Workspace& LwprModel::Check(const Eigen::Ref<const Eigen::VectorXd>& s,
                                       const Eigen::Ref<const Eigen::VectorXd>& a,
                                       Eigen::Index result_size, ModelWorkspace& base,
                                       const char* what) const {
  CheckCall(s, a, base, what);
  CheckResult(result_size, 1, 1, what);
  return static_cast<Workspace&>(base);
}

void LwprModel::MaxActivation(const Eigen::Ref<const Eigen::VectorXd>& s,
                              const Eigen::Ref<const Eigen::VectorXd>& a,
                              Eigen::Ref<Eigen::VectorXd> w, ModelWorkspace& base) const {
  Workspace& ws = Check(s, a, w.size(), base, "MaxActivation");
  Normalize(s, a, ws);
  for (int i = 0; i < num_outputs(); ++i) {
    double w_max = 0.0;
    for (const Field& f : fields_[i]) {
      w_max = std::max(w_max, Activation(f.D, diagonal_, ws.x, f.c, ws.dx, ws.Dx));
    }
    w[i] = w_max;
  }
}

void LwprModel::Confidence(const Eigen::Ref<const Eigen::VectorXd>& s,
                           const Eigen::Ref<const Eigen::VectorXd>& a,
                           Eigen::Ref<Eigen::VectorXd> bound, ModelWorkspace& base) const {
  Workspace& ws = Check(s, a, bound.size(), base, "Confidence");
  Normalize(s, a, ws);
  const double cutoff = lwpr_.options().cutoff;
  for (int i = 0; i < num_outputs(); ++i) {
    // Per field sigma_k^2 = gamma_k (1 + w_k sum_j s_j^2 / SSs2_j); the bound is
    // sqrt(|sum w sigma^2 + sum w yhat_k^2 - (sum w yhat_k) yhat|) / sum w.
    double sum_w = 0.0, sum_wy = 0.0, sum_wyy = 0.0, sum_conf = 0.0;
    for (const Field& f : fields_[i]) {
      const double w = Activation(f.D, diagonal_, ws.x, f.c, ws.dx, ws.Dx);
      if (!(w > cutoff)) continue;
      const LwprReceptiveField& rf = lwpr_.fields(f.output)[f.index];
      ws.xu = ws.x - f.mean_x;
      double y = f.beta0, s2 = 0.0;
      for (int j = 0; j < f.projections; ++j) {
        const double sj = rf.U.col(j).dot(ws.xu);
        ws.xu -= rf.P.col(j) * sj;
        y += rf.beta[j] * sj;
        s2 += sj * sj / rf.SSs2[j];
      }
      sum_w += w;
      sum_wy += w * y;
      sum_wyy += w * y * y;
      sum_conf += w * f.gamma * (1.0 + w * s2);
    }
    bound[i] = sum_w > 0.0
                   ? lwpr_.options().norm_out[i] *
                         std::sqrt(std::abs(sum_conf + sum_wyy - sum_wy * sum_wy / sum_w)) / sum_w
                   : std::numeric_limits<double>::infinity();
  }
}

bool LwprModel::Trusted(const Eigen::Ref<const Eigen::VectorXd>& s,
                        const Eigen::Ref<const Eigen::VectorXd>& a, ModelWorkspace& base) const {
  Workspace& ws = static_cast<Workspace&>(base);
  Normalize(s, a, ws);
  const double w_gen = lwpr_.options().w_gen;
  for (int i = 0; i < num_outputs(); ++i) {
    bool covered = false;
    for (const Field& f : fields_[i]) {
      if (Activation(f.D, diagonal_, ws.x, f.c, ws.dx, ws.Dx) > w_gen) {
        covered = true;
        break;
      }
    }
    if (!covered) return false;
  }
  return true;
}

LwprModel MakeLwprModel(ModelDescription description, Lwpr lwpr,
                        const Eigen::Ref<const Eigen::MatrixXd>& Z,
                        const Eigen::Ref<const Eigen::MatrixXd>& Y) {
  if (Z.cols() != lwpr.num_inputs() || Y.cols() != lwpr.num_outputs() || Z.rows() != Y.rows() ||
      Z.rows() < 1 || !Z.allFinite() || !Y.allFinite()) {
    throw Error("lwpr model: expected finite N x " + std::to_string(lwpr.num_inputs()) +
                " inputs and N x " + std::to_string(lwpr.num_outputs()) +
                " targets with N >= 1, got " + Shape(Z) + " and " + Shape(Y));
  }
  if (description.input_min.size() == 0) description.input_min = Z.colwise().minCoeff();
  if (description.input_max.size() == 0) description.input_max = Z.colwise().maxCoeff();
  if (description.noise_covariance.size() != 0) {
    return LwprModel(std::move(description), std::move(lwpr));
  }
  // The residuals of the model itself on its training data.
  LwprModel model(description, lwpr);
  const auto ws = model.MakeWorkspace();
  const int n_s = model.num_state();
  Eigen::VectorXd y(model.num_outputs());
  Eigen::MatrixXd sigma = Eigen::MatrixXd::Zero(model.num_outputs(), model.num_outputs());
  for (Eigen::Index t = 0; t < Z.rows(); ++t) {
    model.Predict(Z.row(t).head(n_s).transpose(), Z.row(t).tail(model.num_action()).transpose(), y,
                  *ws);
    y = Y.row(t).transpose() - y;
    sigma.noalias() += y * y.transpose();
  }
  description.noise_covariance = sigma / static_cast<double>(Z.rows());
  return LwprModel(std::move(description), std::move(lwpr));
}

}  // namespace cml
