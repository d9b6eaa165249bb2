// LARS with the lasso modification on the Gram matrix (Efron et al. 2004).
//
// Notation: A is the active set (in entry order), s_A the signs of the active
// correlations, b the coefficients (k), c = X^T y - G b the correlations of the features
// with the current residual and C = max_j |c_j|. Between knots the coefficients move
// along d = G_AA^{-1} s_A: then every active correlation shrinks at the same rate,
// c_A(gamma) = (C - gamma) s_A, and the step ends when an inactive correlation catches up
// (eq. 2.13) or an active coefficient reaches zero (section 3.1, the lasso drop). The
// direction d is the equiangular direction of eq. 2.6 scaled by 1 / A_A, so gamma here is
// the decrease of C, in the units of the correlations.
#include "cml/lars.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "cml/error.h"

namespace cml {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
// Active features the path's working matrices have room for at first; doubled as needed.
constexpr int kInitialCapacity = 64;

// Throws unless 0 <= value < 1.
void CheckFraction(const char* name, double value) {
  if (!(value >= 0.0 && value < 1.0)) {
    std::ostringstream os;
    os << "LarsOptions::" << name << ": expected a value in [0, 1), got " << value;
    throw Error(os.str());
  }
}

// Throws cml::Error when the sufficient statistics are inconsistent or not finite.
void ValidateInputs(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                    const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples) {
  std::ostringstream os;
  os << "LassoPath: ";
  if (gram.rows() != gram.cols()) {
    os << "expected a square Gram matrix, got " << gram.rows() << " x " << gram.cols();
    throw Error(os.str());
  }
  if (xty.size() != gram.rows()) {
    os << "expected X^T y of size " << gram.rows() << " (the Gram's), got " << xty.size();
    throw Error(os.str());
  }
  if (num_samples < 1) {
    os << "expected num_samples >= 1, got " << num_samples;
    throw Error(os.str());
  }
  if (!std::isfinite(yty) || yty < 0.0) {
    os << "expected a finite y^T y >= 0, got " << yty;
    throw Error(os.str());
  }
  if (!gram.allFinite() || !xty.allFinite()) {
    os << "the Gram matrix or X^T y holds NaN or Inf; check the data for non-finite values";
    throw Error(os.str());
  }
  const long k = gram.rows();
  for (long j = 0; j < k; ++j) {
    if (gram(j, j) < 0.0) {
      os << "expected a positive semidefinite Gram matrix, got G(" << j << "," << j
         << ") = " << gram(j, j);
      throw Error(os.str());
    }
  }
  // Symmetry up to rounding, relative to the largest diagonal entry.
  const double max_diag = k > 0 ? gram.diagonal().maxCoeff() : 0.0;
  const double symmetry_tolerance = 1e-9 * max_diag;
  for (long j = 0; j < k; ++j) {
    for (long i = j + 1; i < k; ++i) {
      if (std::abs(gram(i, j) - gram(j, i)) > symmetry_tolerance) {
        os << "expected a symmetric Gram matrix, got G(" << i << "," << j << ") = " << gram(i, j)
           << " and G(" << j << "," << i << ") = " << gram(j, i);
        throw Error(os.str());
      }
    }
  }
}

// The path's working state, allocated once at size k. One step costs O(|A|^2) for the
// direction and O((k - |A|) |A|) for the inactive correlations; a drop O(k |A|) more.
class LarsSolver {
 public:
  LarsSolver(const Eigen::Ref<const Eigen::MatrixXd>& gram,
             const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
             const LarsOptions& options, const LarsKnotVisitor* visit)
      : gram_(gram),
        xty_(xty),
        yty_(yty),
        num_samples_(num_samples),
        options_(options),
        visit_(visit),
        k_(static_cast<int>(gram.rows())),
        max_steps_(options.max_steps > 0 ? options.max_steps : 8 * std::max(k_, 1)),
        max_active_(options.centred ? num_samples - 1 : num_samples),
        new_row_(k_),
        rotated_(k_),
        inverse_diagonal_(k_),
        signs_(k_),
        half_solved_signs_(k_),
        direction_(k_),
        active_coefficients_(k_),
        correlations_(k_),
        direction_correlations_(k_),
        entry_steps_(k_),
        drop_steps_(k_),
        dropped_now_(k_, false) {
    active_.reserve(k_);
    entrants_.reserve(k_);
    inactive_.reserve(k_);
    Reserve(std::min(k_, kInitialCapacity));
  }

  LarsPath Run() {
    // Constant features (no variance after centring) can never enter: set them aside.
    const double max_diag = k_ > 0 ? gram_.diagonal().maxCoeff() : 0.0;
    for (int j = 0; j < k_; ++j) {
      if (gram_(j, j) > options_.constant_tolerance * max_diag) {
        inactive_.push_back(j);
      } else {
        SetAside(j, "constant");
      }
    }

    // Knot 0: the empty model, c = X^T y; C_0 = max_j |x_j^T y| gives alpha_max.
    max_diag_ = max_diag;
    correlations_ = xty_;
    UpdateMaxCorrelation();
    initial_max_ = max_correlation_;
    correlation_scale_ = initial_max_;
    RecordKnot();
    if (initial_max_ == 0.0 || inactive_.empty()) {
      path_.termination = FinalReason();
      return Finish();
    }
    const double tie_margin = options_.tie_tolerance * initial_max_;
    CollectTiedEntrants(tie_margin);

    while (true) {
      // Stop once the residual is uncorrelated with every feature (an exact fit).
      const int knot = knots_ - 1;
      if (knot > 0 &&
          max_correlation_ <= options_.zero_correlation_tolerance * correlation_scale_) {
        path_.termination = FinalReason();
        break;
      }

      // Activate this knot's entrants (ties enter together) while the data admit more.
      for (int j : entrants_) {
        if (static_cast<long>(active_.size()) >= max_active_) break;
        if (AddToActiveSet(j)) path_.events.push_back({knot, LarsEvent::Kind::kAdd, j});
      }
      LastKnot().active = active_;
      if (active_.empty()) {
        path_.termination = FinalReason();
        break;
      }
      if (path_.steps >= max_steps_) {
        path_.termination = LarsTermination::kMaxSteps;
        break;
      }
      const int m = static_cast<int>(active_.size());

      // Equiangular direction: d = G_AA^{-1} s_A = L^{-T} w from the Cholesky factor
      // G_AA = L L^T, with w = L^{-1} s_A kept up to date on every add and drop.
      auto d = direction_.head(m);
      d = half_solved_signs_.head(m);
      SolveFactorTransposed(d);

      // Rate of change of the inactive correlations along d: a_j = G_{jA} d, one contiguous
      // dot product each. The active ones need none: G_AA d = s_A.
      for (int j : inactive_) direction_correlations_(j) = cross_gram_.col(j).head(m).dot(d);

      // Step to the next entry (eq. 2.13): the smallest gamma > 0 with
      // c_j - gamma a_j = +-(C - gamma) for an inactive j. None once the active features
      // span the data: every correlation then shrinks in proportion to C, and reaches the
      // boundary only at the exact fit. A feature dropped at this knot sits on the
      // boundary of its own sign, which it leaves; it can only come back on the opposite one.
      const double big_c = max_correlation_;
      double gamma_enter = kInfinity;
      if (static_cast<long>(m) < max_active_) {
        for (int j : inactive_) {
          const double c = correlations_(j);
          const double a = direction_correlations_(j);
          const bool upper_allowed = !dropped_now_[j] || c < 0.0;
          const bool lower_allowed = !dropped_now_[j] || c >= 0.0;
          double step = kInfinity;
          if (upper_allowed && 1.0 - a > 0.0) {
            step = std::min(step, std::max(big_c - c, 0.0) / (1.0 - a));
          }
          if (lower_allowed && 1.0 + a > 0.0) {
            step = std::min(step, std::max(big_c + c, 0.0) / (1.0 + a));
          }
          entry_steps_(j) = step;
          gamma_enter = std::min(gamma_enter, step);
        }
      }

      // Lasso modification (section 3.1): the step at which an active coefficient
      // would cross zero, -b_j / d_j where b_j and d_j have opposite signs.
      const auto b = active_coefficients_.head(m).array();
      drop_steps_.head(m) = (b * d.array() < 0.0).select(-b / d.array(), kInfinity);
      const double gamma_drop = drop_steps_.head(m).minCoeff();

      // Step length: the first of entry, drop, or the least-squares fit of A (gamma = C).
      const double gamma = std::min({gamma_enter, gamma_drop, big_c});
      const bool reaches_least_squares = gamma == big_c;
      // Move along d: b_A += gamma d, the active correlations shrink together to
      // (C - gamma) s_A, and every inactive one moves by -gamma a_j.
      active_coefficients_.head(m) += gamma * d;
      for (int i = 0; i < m; ++i) correlations_(active_[i]) = (big_c - gamma) * signs_(i);
      for (int j : inactive_) correlations_(j) -= gamma * direction_correlations_(j);
      ++path_.steps;

      // The features that could enter at this step, before the drops join the inactive.
      next_entrants_.clear();
      if (gamma_enter <= gamma + tie_margin) {
        for (int j : inactive_) {
          if (entry_steps_(j) <= gamma + tie_margin) next_entrants_.push_back(j);
        }
      }

      // Every active coefficient that reaches zero at this step leaves (several may),
      // from the last position down so that earlier positions stay valid.
      std::fill(dropped_now_.begin(), dropped_now_.end(), false);
      const int next_knot = knot + 1;
      for (int i = m - 1; i >= 0; --i) {
        if (drop_steps_(i) > gamma + tie_margin) continue;
        const int j = active_[i];
        RemoveFromActiveSet(i);
        dropped_now_[j] = true;
        path_.events.push_back({next_knot, LarsEvent::Kind::kDrop, j});
      }

      // The new knot: C of the new residual, RSS; unless the visitor stopped the path at
      // the last one (which is then the path's end).
      UpdateMaxCorrelation();
      if (!RecordKnot()) {
        path_.termination = LarsTermination::kStopped;
        break;
      }
      if (reaches_least_squares) {
        LastKnot().active = active_;
        path_.termination = FinalReason();
        break;
      }

      // Next entrants: those whose entry step was this one, and any others now tied at C
      // (a feature dropped here does not re-enter at the same knot).
      CollectTiedEntrants(tie_margin);
      for (int j : next_entrants_) {
        if (std::find(entrants_.begin(), entrants_.end(), j) == entrants_.end())
          entrants_.push_back(j);
      }
    }
    return Finish();
  }

 private:
  // C = max_j |c_j| over usable features, and a bound on the rounding scale of c,
  // C_0 + max_j G_jj ||b||_1 (since |G_jl| <= max_j G_jj for a Gram matrix).
  void UpdateMaxCorrelation() {
    double largest = 0.0;
    for (int j : active_) largest = std::max(largest, std::abs(correlations_(j)));
    for (int j : inactive_) largest = std::max(largest, std::abs(correlations_(j)));
    max_correlation_ = largest;
    const int m = static_cast<int>(active_.size());
    correlation_scale_ = initial_max_ + max_diag_ * active_coefficients_.head(m).lpNorm<1>();
  }

  // Appends the knot at the current coefficients; RSS = yty - b^T (X^T y + c). A visited
  // path keeps one knot, handed over once it is complete: when the next one starts.
  // Returns false when the visitor asked to stop at the knot before this one.
  bool RecordKnot() {
    if (visit_ != nullptr && knots_ > 0 && !(*visit_)(pending_)) {
      stopped_ = true;
      return false;
    }
    LarsKnot& knot = visit_ != nullptr ? pending_ : path_.knots.emplace_back();
    ++knots_;
    knot.alpha = max_correlation_ / static_cast<double>(num_samples_);
    knot.active = active_;
    knot.coefficients.setZero(k_);
    knot.df = 0;
    double explained = 0.0;
    for (size_t i = 0; i < active_.size(); ++i) {
      const int j = active_[i];
      const double b = active_coefficients_(static_cast<Eigen::Index>(i));
      knot.coefficients(j) = b;
      explained += b * (xty_(j) + correlations_(j));
      knot.df += b != 0.0;
    }
    knot.rss = std::max(0.0, yty_ - explained);
    return true;
  }

  LarsKnot& LastKnot() { return visit_ != nullptr ? pending_ : path_.knots.back(); }

  LarsPath Finish() {
    if (visit_ != nullptr && !stopped_) (*visit_)(pending_);
    return std::move(path_);
  }

  // Inactive usable features (not dropped at this knot) with |c_j| within the tie
  // margin of C, in decreasing |c_j| (lowest index first among equals).
  void CollectTiedEntrants(double tie_margin) {
    entrants_.clear();
    for (int j : inactive_) {
      const double size = std::abs(correlations_(j));
      if (dropped_now_[j] || size < max_correlation_ - tie_margin) continue;
      // Insertion in order: a tie is rarely more than a few features.
      auto place = entrants_.end();
      while (place != entrants_.begin() && std::abs(correlations_(*(place - 1))) < size) --place;
      entrants_.insert(place, j);
    }
  }

  // The two triangular solves with the leading |x| x |x| block of L, on contiguous
  // columns of L. They multiply by 1 / L_ii, which keeps divisions out of the chain of
  // dependent operations (Eigen's triangular solver divides at every row).
  //   L x = b, in place: forward substitution, one axpy per column.
  void SolveFactor(Eigen::Ref<Eigen::VectorXd> x) const {
    const int m = static_cast<int>(x.size());
    for (int i = 0; i < m; ++i) {
      x(i) *= inverse_diagonal_(i);
      x.tail(m - 1 - i) -= x(i) * chol_.col(i).segment(i + 1, m - 1 - i);
    }
  }
  //   L^T x = b, in place: back substitution, one dot product per column.
  void SolveFactorTransposed(Eigen::Ref<Eigen::VectorXd> x) const {
    const int m = static_cast<int>(x.size());
    for (int i = m - 1; i >= 0; --i) {
      const int rest = m - 1 - i;
      x(i) = (x(i) - chol_.col(i).segment(i + 1, rest).dot(x.tail(rest))) * inverse_diagonal_(i);
    }
  }

  // Cholesky update: appends row j to L (G_AA = L L^T) by one triangular solve,
  // l = L^{-1} G_Aj, L_jj = sqrt(G_jj - |l|^2). A feature whose orthogonal residual is
  // negligible relative to G_jj is collinear with A and is set aside for good.
  bool AddToActiveSet(int j) {
    const int m = static_cast<int>(active_.size());
    if (m + 1 > capacity_) Reserve(std::min(k_, 2 * capacity_));
    auto row = new_row_.head(m);
    row = cross_gram_.col(j).head(m);
    SolveFactor(row);
    const double residual = gram_(j, j) - row.squaredNorm();
    if (!(residual > options_.collinearity_tolerance * gram_(j, j))) {
      SetAside(j, "collinear with active features");
      return false;
    }
    chol_.row(m).head(m) = row.transpose();
    chol_(m, m) = std::sqrt(residual);
    inverse_diagonal_(m) = 1.0 / chol_(m, m);
    signs_(m) = correlations_(j) >= 0.0 ? 1.0 : -1.0;
    active_coefficients_(m) = 0.0;
    // w = L^{-1} s_A gains one entry: w_m = (s_m - l^T w) / L_mm.
    half_solved_signs_(m) = (signs_(m) - row.dot(half_solved_signs_.head(m))) / chol_(m, m);
    active_.push_back(j);
    inactive_.erase(std::find(inactive_.begin(), inactive_.end(), j));
    for (int c : inactive_) cross_gram_(m, c) = gram_(j, c);
    return true;
  }

  // Cholesky downdate: deletes row p of L, which leaves one nonzero above the diagonal
  // in each of columns p + 1 .. m - 1; Givens rotations on the column pairs (q, q + 1),
  // contiguous in memory, restore the lower triangle of the (m - 1) x (m - 1) factor.
  // The same rotations carry w = L^{-1} s_A over to the new factor. O(m^2).
  void RemoveFromActiveSet(int p) {
    const int m = static_cast<int>(active_.size());
    // Column c keeps its rows from max(c, p + 1) on, one up (column c > p then has its
    // old diagonal entry just above the diagonal).
    for (int c = 0; c < m; ++c) {
      double* column = chol_.col(c).data();
      const int first = std::max(c, p + 1);
      std::copy(column + first, column + m, column + first - 1);
      column[m - 1] = 0.0;
    }
    for (int q = p; q + 1 < m; ++q) {
      const double x = chol_(q, q);
      const double y = chol_(q, q + 1);
      const double inverse_rho = 1.0 / std::sqrt(x * x + y * y);
      const double cs = x * inverse_rho;
      const double sn = y * inverse_rho;
      // (left, right) <- (cs left + sn right, cs right - sn left) on rows q .. m - 2, in
      // whole-vector operations so that they vectorize.
      auto left = chol_.col(q).segment(q, m - 1 - q);
      auto right = chol_.col(q + 1).segment(q, m - 1 - q);
      auto saved = rotated_.head(m - 1 - q);
      saved = left;
      left = cs * left + sn * right;
      right = cs * right - sn * saved;
      const double wa = half_solved_signs_(q);
      const double wb = half_solved_signs_(q + 1);
      half_solved_signs_(q) = cs * wa + sn * wb;
      half_solved_signs_(q + 1) = cs * wb - sn * wa;
    }
    chol_.col(m - 1).head(m).setZero();
    for (int q = p; q + 1 < m; ++q) inverse_diagonal_(q) = 1.0 / chol_(q, q);
    for (int q = p; q + 1 < m; ++q) {
      signs_(q) = signs_(q + 1);
      active_coefficients_(q) = active_coefficients_(q + 1);
    }
    // In G_{A,I} the rows under p move up by one, and the leaving feature's column is
    // gathered afresh.
    for (int c : inactive_) {
      double* column = cross_gram_.col(c).data();
      std::copy(column + p + 1, column + m, column + p);
    }
    const int j = active_[p];
    active_.erase(active_.begin() + p);
    for (int i = 0; i < m - 1; ++i) cross_gram_(i, j) = gram_(active_[i], j);
    inactive_.insert(std::lower_bound(inactive_.begin(), inactive_.end(), j), j);
  }

  // Room for active sets of `capacity` features in L (capacity^2) and G_{A,I}
  // (capacity x k), keeping the leading |A| rows: memory grows with the active set, not k^2.
  void Reserve(int capacity) {
    const int m = static_cast<int>(active_.size());
    Eigen::MatrixXd chol = Eigen::MatrixXd::Zero(capacity, capacity);
    Eigen::MatrixXd cross(capacity, k_);
    if (m > 0) {  // the first call finds the matrices empty (0 x 0)
      chol.topLeftCorner(m, m) = chol_.topLeftCorner(m, m);
      cross.topRows(m) = cross_gram_.topRows(m);
    }
    chol_.swap(chol);
    cross_gram_.swap(cross);
    capacity_ = capacity;
  }

  // Never to enter: off the inactive list for good.
  void SetAside(int j, const char* reason) {
    const auto it = std::find(inactive_.begin(), inactive_.end(), j);
    if (it != inactive_.end()) inactive_.erase(it);
    path_.set_aside.push_back({j, reason});
  }

  // Why a path ended that was not stopped by the step limit: every usable feature
  // active, the active set at the sample limit, or no correlation left (an exact fit
  // or an empty active set).
  LarsTermination FinalReason() const {
    if (inactive_.empty()) return LarsTermination::kAllEntered;
    if (static_cast<long>(active_.size()) >= max_active_) return LarsTermination::kSampleLimit;
    return LarsTermination::kZeroCorrelation;
  }

  const Eigen::Ref<const Eigen::MatrixXd>& gram_;
  const Eigen::Ref<const Eigen::VectorXd>& xty_;
  const double yty_;
  const long num_samples_;
  const LarsOptions& options_;
  const LarsKnotVisitor* const visit_;  // null: the knots are stored in path_
  const int k_;
  const int max_steps_;
  const long max_active_;  // N - 1 after centring, N without

  int capacity_ = 0;                        // active features L and G_{A,I} have room for
  Eigen::MatrixXd chol_;                    // L (lower), G_AA = L L^T, top-left |A| x |A|
  Eigen::VectorXd new_row_;                 // the row an entering feature adds to L
  Eigen::MatrixXd cross_gram_;              // G_{A,I}: column j = G_{A,j} for inactive j
                                            // (capacity x k)
  Eigen::VectorXd rotated_;                 // a column segment saved during a rotation
  Eigen::VectorXd inverse_diagonal_;        // 1 / L_ii
  Eigen::VectorXd signs_;                   // s_A, by position in active_
  Eigen::VectorXd half_solved_signs_;       // w = L^{-1} s_A, by position
  Eigen::VectorXd direction_;               // d = G_AA^{-1} s_A, by position
  Eigen::VectorXd active_coefficients_;     // b_A, by position (b is 0 off A)
  Eigen::VectorXd correlations_;            // c = X^T y - G b (k)
  Eigen::VectorXd direction_correlations_;  // a_j = G_{jA} d of the inactive features (k)
  Eigen::VectorXd entry_steps_;             // eq. 2.13 step of each inactive feature
  Eigen::VectorXd drop_steps_;              // section 3.1 step, by position in active_
  std::vector<int> active_;                 // A in entry order
  std::vector<int> inactive_;               // usable features off A, in increasing index
  std::vector<int> entrants_;               // features entering at the current knot
  std::vector<int> next_entrants_;          // those whose entry step was the last step
  std::vector<char> dropped_now_;           // dropped at the current knot
  double max_correlation_ = 0.0;            // C
  double initial_max_ = 0.0;                // C_0
  double correlation_scale_ = 0.0;          // rounding scale of c
  double max_diag_ = 0.0;                   // max_j G_jj
  LarsPath path_;
  LarsKnot pending_;      // the knot a visited path is at
  int knots_ = 0;         // knots recorded
  bool stopped_ = false;  // the visitor asked to stop
};

}  // namespace

void LarsOptions::Validate() const {
  if (max_steps < 0) {
    throw Error("LarsOptions::max_steps: expected >= 0 (0 means 8 * k), got " +
                std::to_string(max_steps));
  }
  CheckFraction("collinearity_tolerance", collinearity_tolerance);
  CheckFraction("constant_tolerance", constant_tolerance);
  CheckFraction("tie_tolerance", tie_tolerance);
  CheckFraction("zero_correlation_tolerance", zero_correlation_tolerance);
}

const char* ToString(LarsTermination t) {
  switch (t) {
    case LarsTermination::kAllEntered:
      return "all-entered";
    case LarsTermination::kSampleLimit:
      return "sample-limit";
    case LarsTermination::kZeroCorrelation:
      return "zero-correlation";
    case LarsTermination::kMaxSteps:
      return "max-steps";
    case LarsTermination::kStopped:
      return "stopped";
  }
  return "unknown";
}

LarsPath LassoPath(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                   const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
                   const LarsOptions& options) {
  options.Validate();
  ValidateInputs(gram, xty, yty, num_samples);
  LarsSolver solver(gram, xty, yty, num_samples, options, nullptr);
  return solver.Run();
}

LarsPath LassoPath(const Eigen::Ref<const Eigen::MatrixXd>& gram,
                   const Eigen::Ref<const Eigen::VectorXd>& xty, double yty, long num_samples,
                   const LarsOptions& options, const LarsKnotVisitor& visit) {
  options.Validate();
  ValidateInputs(gram, xty, yty, num_samples);
  LarsSolver solver(gram, xty, yty, num_samples, options, &visit);
  return solver.Run();
}

}  // namespace cml
