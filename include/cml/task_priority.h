// Prioritized (task-stack) least squares, the pieces of the controller's step
// (docs/control.md, "Task stack"):
//   DampedLeastSquares  x = J^# b with adaptive damping (Nakamura & Hanafusa 1986,
//                       Maciejewski & Klein 1988), through the smaller Gram matrix;
//   NullSpaceProjector  P onto the directions the higher levels leave free, and its
//                       restriction to the coordinates not yet saturated;
//   TaskStack           levels solved in priority order, each in the null space of the ones
//                       above (Siciliano & Slotine 1991; Nakamura 1991), under box limits on
//                       the solution by saturation in the null space (SNS: Flacco, De Luca &
//                       Khatib 2012, "Prioritized multi-task motion control of redundant
//                       robots under hard joint constraints", IROS; T-RO 31(3), 2015).
// Notation: a level k asks for the change x_k (n_k) of its rows, J_k (n_k x m) maps the
// solution (m, the actions' step) to it. Every class sizes its buffers at construction;
// Compute, Solve and friends allocate nothing.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

namespace cml {

// Adaptive damping (docs/control.md, "lambda"): with r = sigma_min / scale,
//   lambda^2 = (damping scale)^2 (1 - (r / singular_ratio)^2)   if r < singular_ratio, else 0,
// scale = sigma_max(J) unless given.
struct DampingOptions {
  double damping = 0.1;          // lambda_0 relative to the scale, > 0
  double singular_ratio = 1e-2;  // in (0, 1): damping and "singular" below this ratio
};

// x = J^T (J J^T + lambda^2 I)^-1 b = (J^T J + lambda^2 I)^-1 J^T b for J (rows x cols) of a
// fixed shape, through the smaller Gram matrix (cols x cols when cols <= rows). Its
// eigenvalues (cyclic Jacobi, Golub & Van Loan 8.5) give the singular values and the
// directions J acts on; the damped system is solved by Cholesky when J can have full rank
// and, for a J of lower structural rank (projected into a null space), through the
// eigenvectors with the structural zeros left out.
class DampedLeastSquares {
 public:
  DampedLeastSquares() = default;
  DampedLeastSquares(int rows, int cols, DampingOptions options = {});  // allocates

  int rows() const { return static_cast<int>(J_.rows()); }
  int cols() const { return static_cast<int>(J_.cols()); }

  // Factors J (rows x cols). rank: how many nonzero singular values J can have, in
  // [0, min(rows, cols)], default (-1) min(rows, cols); a J projected into a null space of
  // dimension f has at most min(rows, f), and sigma_min is then the rank-th largest.
  // scale: what the damping and the ratio are relative to (> 0), default (0) sigma_max(J).
  // Throws nothing; sizes are asserted.
  void Compute(const Eigen::Ref<const Eigen::MatrixXd>& J, int rank = -1, double scale = 0.0);
  // x (cols) = J^# b (rows), of the last Compute. 0 when J = 0 or the solve fails.
  void Solve(const Eigen::Ref<const Eigen::VectorXd>& b, Eigen::Ref<Eigen::VectorXd> x);

  double sigma_min() const { return sigma_min_; }  // the rank-th largest singular value
  double sigma_max() const { return sigma_max_; }
  double lambda() const { return lambda_; }
  // sigma_min / scale < singular_ratio, or J = 0 (the damping is active).
  bool near_singular() const { return near_singular_; }

  // Orthonormal directions (in the cols space) along which J acts with a singular value
  // >= min_sigma (and > 0), among the rank largest: written to the first r columns of V
  // (cols x at least r); returns r.
  int ActingDirections(double min_sigma, Eigen::Ref<Eigen::MatrixXd> V) const;
  // Their number r alone.
  int Rank(double min_sigma) const;

 private:
  DampingOptions options_;
  bool small_system_ = true;  // cols <= rows: the Gram is J^T J (cols x cols), else J J^T
  int rank_ = 0;
  bool full_rank_ = true;  // rank == min(rows, cols): Cholesky
  bool solvable_ = false;  // J != 0 and the factorization succeeded
  double sigma_min_ = 0.0, sigma_max_ = 0.0, lambda_ = 0.0;
  bool near_singular_ = false;
  Eigen::MatrixXd J_;            // (rows x cols) the last J
  Eigen::MatrixXd gram_;         // (p x p), p = min(rows, cols); damped
  Eigen::MatrixXd gram_eig_;     // (p x p) diagonalized copy of the undamped Gram
  Eigen::MatrixXd vectors_;      // (p x p) its eigenvectors
  std::vector<int> order_;       // (p) eigenvalue indices, largest first
  Eigen::VectorXd b_, rhs_, x_;  // (rows), (p), (cols)
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

// P (n x n), the orthogonal projector onto the directions still free: starts as the
// identity; Remove takes out the directions a level acts on; Fix takes out one coordinate
// (a saturated action) while keeping what the higher levels need.
class NullSpaceProjector {
 public:
  NullSpaceProjector() = default;
  explicit NullSpaceProjector(int n);  // allocates

  void Reset();  // P = I
  // P <- P - V V^T for orthonormal V (n x r) inside the range of P.
  void Remove(const Eigen::Ref<const Eigen::MatrixXd>& V);
  // Restricts P to the directions with coordinate j zero: P <- P - p p^T / p_j with
  // p = P e_j, and shift = p / p_j, the free direction that moves coordinate j by 1
  // (shift_j = 1). False, P unchanged, when p_j < min_pivot (coordinate j cannot move
  // without the directions already taken out).
  bool Fix(int j, double min_pivot, Eigen::Ref<Eigen::VectorXd> shift);
  // JP = J P (J with n columns).
  void Project(const Eigen::Ref<const Eigen::MatrixXd>& J, Eigen::Ref<Eigen::MatrixXd> JP) const;

  int size() const { return static_cast<int>(P_.rows()); }
  int dimension() const { return dimension_; }  // rank of P: the free directions
  const Eigen::MatrixXd& matrix() const { return P_; }

 private:
  Eigen::MatrixXd P_;
  int dimension_ = 0;
};

// What a level's solve came to.
enum class LevelStatus {
  kSatisfied,    // its step taken in full: J_k delta = x_k (to 1e-6, AssessLevel)
  kConflicting,  // less than asked, the limits not involved: the higher levels (or the
                 // level's own terms) leave it a least-squares residual
  kLimited,      // less than asked because action or rate limits stopped it (SNS scaled it)
  kSingular,     // J_k itself near singular: sigma_min / sigma_max < singular_ratio (its
                 // solve damped), or J_k = 0
  kSkipped,      // not solved: the step gave the safe action
};
const char* ToString(LevelStatus status);  // "satisfied", ..., "skipped"
std::vector<std::string> LevelStatusNames();

struct LevelResult {
  LevelStatus status = LevelStatus::kSkipped;
  double scale = 1.0;     // the fraction of x_k the limits let through (SNS), in [0, 1]
  double residual = 0.0;  // |J_k delta - x_k| / (|x_k| + |J_k|_F |delta|) (AssessLevel)
  double sigma_min = 0.0, sigma_max = 0.0;  // of J_k itself
  double lambda = 0.0;                      // damping of its solve in the null space
};

// The status of a level's step delta (n_k rows J, asked change x), from its residual
// |J delta - x| / (|x| + |J|_F |delta|) (what it missed, relative to what it asked and to
// what the step moves its rows by; 1 for no step, 0 for all of it): kSingular when
// singular; else kSatisfied when the residual is at most 1e-6; else kLimited when limited;
// else kConflicting. work (at least n_k) scratch. Allocates nothing.
LevelStatus AssessLevel(const Eigen::Ref<const Eigen::MatrixXd>& J,
                        const Eigen::Ref<const Eigen::VectorXd>& x,
                        const Eigen::Ref<const Eigen::VectorXd>& delta, bool singular, bool limited,
                        double& residual, Eigen::Ref<Eigen::VectorXd> work);

struct TaskStackOptions {
  DampingOptions damping;
  // Saturation in the null space: the box lo <= delta <= hi holds and the priorities with
  // it. Off: the levels are solved without limits (the caller clips, breaking priorities).
  bool saturate = true;
  // Below the first level, the solve in the null space is damped (the same formula) when
  // its smallest singular value is below conflict_ratio sigma_max(J_k), the level's own: a
  // direction the higher levels leave it only barely would need a step 1 / ratio times its
  // usual size, which a model off its data turns into a disturbance of the higher levels.
  // In (0, 1); singular_ratio where that is larger.
  double conflict_ratio = 0.1;
};

// Solves the levels in priority order: level k is the damped least-squares solution of
// J_k delta = x_k in the null space of levels 1..k-1 (to the directions they act on with
// a singular value >= singular_ratio sigma_max(J_j): what a level counts as singular it
// leaves to the levels below), damped there below conflict_ratio. With saturate, each level runs
// the SNS loop: an action that would leave its box is fixed at the bound, the others take over its
// part inside the null space of the higher levels, and when that is not enough the level's x_k is
// scaled by the largest factor in [0, 1] that fits (its direction kept); the higher levels are
// never disturbed. Actions with lo = hi are held there.
class TaskStack {
 public:
  TaskStack() = default;
  // rows: n_k per level (L >= 1, each >= 1); cols: m >= 1. Allocates.
  TaskStack(std::vector<int> rows, int cols, TaskStackOptions options);

  int num_levels() const { return static_cast<int>(rows_.size()); }
  int num_rows() const { return begin_.back(); }  // N = sum n_k
  int num_cols() const { return m_; }
  int level_begin(int k) const { return begin_[k]; }  // level k's first row in J and x
  int level_rows(int k) const { return rows_[k]; }

  // J (N x m) the levels' rows stacked, x (N) their targets, lo <= hi (m, +-inf for none)
  // the box on delta (used only with saturate; delta starts at the point of the box nearest
  // 0). delta (m) out; per level results in levels(). Allocates nothing.
  void Solve(const Eigen::Ref<const Eigen::MatrixXd>& J, const Eigen::Ref<const Eigen::VectorXd>& x,
             const Eigen::Ref<const Eigen::VectorXd>& lo,
             const Eigen::Ref<const Eigen::VectorXd>& hi, Eigen::Ref<Eigen::VectorXd> delta);
  // After the caller changed delta (clipped it): the levels' residuals and statuses for
  // that delta; limited tells that limits changed it. Allocates nothing.
  void Assess(const Eigen::Ref<const Eigen::VectorXd>& delta, bool limited);

  const std::vector<LevelResult>& levels() const { return levels_; }
  bool saturated() const { return saturated_; }  // an action was fixed at a bound

 private:
  // One level's SNS loop from delta_ (feasible) in the null space P_; updates delta_ and
  // takes the level's directions out of P_.
  void SolveLevel(int k);
  // Residual and status of level k for delta_ (limited: limits acted on it).
  void Classify(int k, bool limited);

  std::vector<int> rows_, begin_;
  int m_ = 0;
  TaskStackOptions options_;
  std::vector<LevelResult> levels_;
  std::vector<bool> limited_;   // per level: a bound stopped some action in its loop
  std::vector<bool> singular_;  // per level: J_k near singular
  bool saturated_ = false;

  // Buffers sized at setup
  std::vector<DampedLeastSquares> own_;   // per level: J_k alone (singular_ratio)
  std::vector<DampedLeastSquares> proj_;  // per level: J_k P and the SNS iterations (conflict)
  NullSpaceProjector P_;                  // free directions of the levels above
  NullSpaceProjector Pbar_;               // and of the actions saturated in this level
  Eigen::MatrixXd J_;                     // (N x m) copy of J, for Assess
  Eigen::VectorXd x_;                     // (N) copy of x
  Eigen::MatrixXd Jfree_;                 // (max n_k x m) J_k P_0 or J_k P
  Eigen::MatrixXd V_;                     // (m x max n_k) directions a level takes
  Eigen::VectorXd lo_, hi_, tol_;         // (m) the box and its rounding slack
  Eigen::VectorXd delta_, start_, shifted_, a_, b_, best_, shift_;  // (m)
  Eigen::VectorXd r_;                                               // (max n_k)
  std::vector<bool> sat_;  // (m) saturated in the level being solved
};

}  // namespace cml
