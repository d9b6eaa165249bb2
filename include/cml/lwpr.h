// Locally weighted projection regression (LWPR): Vijayakumar & Schaal, "Locally weighted
// projection regression: an O(n) algorithm for incremental real time learning in high
// dimensional space", ICML 2000; Vijayakumar, D'Souza & Schaal, "Incremental online learning
// in high dimensions", Neural Computation 17:2602-2634, 2005. Written here from the
// publications (docs/lwpr.md: the equations, the defaults, where the reference library
// differs). Incremental: one sample at a time, no data kept.
//
// Every output i has its own receptive fields k (as the reference library: "all output
// dimensions are learned separately"). In normalized inputs x = z / norm_in and outputs
// y = y_i / norm_out_i:
//
//   w_k(x)    = exp(-(x - c_k)^T D_k (x - c_k) / 2),    D_k = M_k^T M_k, M_k upper triangular
//   yhat_k(x) = beta0_k + sum_{j<R_k} beta_kj s_kj,      s_kj the PLS projections of x - xbar_k
//   yhat(x)   = sum_k w_k yhat_k(x) / sum_k w_k          (trustworthy fields, w_k > cutoff)
//
// Lwpr is the learner (Update, Fit); LwprModel is what it learned behind the forward model
// interface (kind "lwpr" in model files): prediction, the analytic Jacobian of the mixture,
// the confidence bound and the trust test.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <memory>
#include <vector>

#include "cml/forward_model.h"

namespace cml {

// The learning parameters, named as in the publications and the reference library. The
// defaults are the reference library's (lwpr_init_model), except w_prune (see there).
// Distances are measured in normalized inputs, so init_D and norm_in go together.
struct LwprOptions {
  // Distance metric of a new field: 1x1 (d: d I) or n_in x n_in symmetric positive
  // definite, diagonal when diag_only. 25: activation 0.1 at 0.43 normalized units.
  Eigen::MatrixXd init_D = Eigen::MatrixXd::Constant(1, 1, 25.0);
  // Learning rates of M's elements, 1x1 (all equal) or n_in x n_in (upper triangle used), > 0.
  Eigen::MatrixXd init_alpha = Eigen::MatrixXd::Constant(1, 1, 50.0);
  double penalty = 1e-6;  // gamma of the smoothness penalty (gamma / n_in) sum D_ij^2, >= 0
  // A sample no field activates more than w_gen makes a new field there; in (0, 1).
  double w_gen = 0.1;
  // A sample that activates two fields more than w_prune removes one of them; in
  // (w_gen, 1], 1: never. 0.9, the documented value: the reference code's
  // default 1.0 turns pruning off.
  double w_prune = 0.9;
  // Which of the two goes: false, the smaller field (larger trace of D), as the reference's
  // documentation and its MATLAB code say; true, the wider one, as its C code does.
  bool prune_wider = false;
  // Forgetting factor of each PLS projection, annealed per update of its field from
  // init_lambda towards final_lambda: lambda <- tau_lambda lambda + (1 - tau_lambda) final.
  double init_lambda = 0.999;     // (0, 1]: memory of about 1000 samples at first
  double final_lambda = 0.99999;  // (0, 1]
  double tau_lambda = 0.9999;     // [0, 1]
  double init_S2 = 1e-10;         // initial sum of squared projections, > 0
  // A projection is added when it lowers the leave-one-out error below this fraction of
  // the previous one's; (0, 1].
  double add_threshold = 0.5;
  bool update_D = true;      // adapt distance metrics by gradient descent
  bool diag_only = true;     // diagonal distance metrics (fast; try first, says the reference)
  bool meta = false;         // second-order learning rates (IDBD, Sutton 1992)
  double meta_rate = 250;    // IDBD's rate, > 0
  Eigen::VectorXd norm_in;   // (n_in) input scales, > 0 (the expected ranges); empty: ones
  Eigen::VectorXd norm_out;  // (n_out) output scales, > 0; empty: ones
  // Prediction only: fields activated at most this much are left out; [0, 1).
  double cutoff = 0.001;
  // A bound on memory (not in the publications): once all outputs together have this many
  // fields, no field is made; a sample that would make one updates the active fields only,
  // and is counted (Lwpr::refused). Each field holds five n_in x n_in matrices: 67 KB at 41
  // inputs, so the default bounds that model near 1.4 GB. >= 1.
  int max_fields = 20000;

  // Throws cml::Error naming the parameter ("w_gen: expected a number in (0, 1), got 1.5").
  void Validate(int num_inputs, int num_outputs) const;
};

// One receptive field of one output, in normalized units (n = n_in inputs, R projections;
// column j of each n x R matrix belongs to projection j). The names of the statistics are
// the reference library's. A model file holds all of it, so that learning can go on.
struct LwprReceptiveField {
  Eigen::VectorXd c;          // centre (n)
  Eigen::MatrixXd M;          // upper triangular (diagonal with diag_only), D = M^T M (n x n)
  Eigen::MatrixXd D;          // distance metric, derived from M (n x n)
  Eigen::MatrixXd alpha;      // learning rates of M's elements (n x n, upper triangle)
  Eigen::MatrixXd b;          // log learning rates, meta learning's state (n x n, upper triangle)
  Eigen::MatrixXd h;          // meta learning's memory terms (n x n, upper triangle)
  double beta0 = 0.0;         // intercept: the weighted mean of y
  Eigen::VectorXd mean_x;     // weighted mean of x (n)
  Eigen::MatrixXd U;          // projection directions, unit length (n x R)
  Eigen::MatrixXd P;          // input reductions: z_{j+1} = z_j - p_j s_j (n x R)
  Eigen::VectorXd beta;       // regression coefficient of each projection (R)
  Eigen::MatrixXd SXresYres;  // discounted sums of w t_j z_j, giving U (n x R)
  Eigen::VectorXd SSs2;       // discounted sums of w s_j^2 (R)
  Eigen::VectorXd SSYres;     // discounted sums of w t_j s_j (R)
  Eigen::MatrixXd SSXres;     // discounted sums of w s_j z_j (n x R)
  Eigen::VectorXd H, r;       // memory traces of the leave-one-out gradient (R)
  Eigen::VectorXd sum_w;      // discounted sums of w (R)
  Eigen::VectorXd sum_e_cv2;  // discounted sums of w e_cv,j^2, leave-one-out (R)
  Eigen::VectorXd n_data;     // discounted sample counts (R)
  Eigen::VectorXd lambda;     // forgetting factors (R)
  double sum_e2 = 0.0;        // discounted sum of w e^2, the fitted error
  double SSp = 0.0;           // for the confidence bound
  bool trustworthy = false;   // seen more than 2 n samples; only these predict

  int num_projections() const { return static_cast<int>(beta.size()); }
};

// What a Fit did.
struct LwprFitSummary {
  long updates = 0;  // samples learned (rows times epochs)
  // Per epoch: the mean squared error of the predictions the updates make (as the
  // reference's: the mixture of the fields just updated by the sample) over the targets'
  // variance, averaged over the outputs.
  std::vector<double> train_nmse;
  std::vector<int> fields;  // per output, after the fit
  std::vector<int> pruned;  // per output, fields removed during the fit
  // Per output, samples of the fit that would have made a field beyond max_fields.
  std::vector<long> refused;
};

class Lwpr {
 public:
  // A learner without fields. Throws cml::Error for sizes < 1 or invalid options.
  Lwpr(int num_inputs, int num_outputs, LwprOptions options = {});
  // A learner in a saved state: fields[i] are output i's. Throws cml::Error naming what is
  // inconsistent as the model file does ("outputs[0].receptive_fields[3].M: ...").
  Lwpr(int num_inputs, LwprOptions options, std::vector<std::vector<LwprReceptiveField>> fields);

  int num_inputs() const { return num_inputs_; }
  int num_outputs() const { return static_cast<int>(fields_.size()); }
  // The options with their sizes filled in: init_D and init_alpha n_in x n_in, norm_in
  // (n_in), norm_out (n_out).
  const LwprOptions& options() const { return options_; }
  const std::vector<LwprReceptiveField>& fields(int output) const { return fields_[output]; }
  int num_fields() const;  // over all outputs
  // Samples of output i that would have made a field beyond max_fields, so far.
  long refused(int output) const { return refused_[output]; }

  // Learns one sample: inputs x (n_in), targets y (n_out), original units. Throws
  // cml::Error for a sample of the wrong width or with non-finite values, unchanged then.
  void Update(const Eigen::Ref<const Eigen::VectorXd>& x,
              const Eigen::Ref<const Eigen::VectorXd>& y);
  // epochs passes over the rows of X (N x n_in) and Y (N x n_out), each pass in a random
  // order drawn from seed. Checks everything first: on cml::Error the learner is unchanged.
  LwprFitSummary Fit(const Eigen::Ref<const Eigen::MatrixXd>& X,
                     const Eigen::Ref<const Eigen::MatrixXd>& Y, int epochs, std::uint64_t seed);

 private:
  struct Regression {
    double prediction;  // yhat_k after the update, normalized
    double e_cv;        // leave-one-out error of the last projection in use
    double e;           // error after the update
  };
  // Learns a normalized sample in output i's fields; returns the prediction made on the way.
  double UpdateOutput(int i, const Eigen::VectorXd& x, double y);
  double UpdateMeans(LwprReceptiveField& rf, const Eigen::VectorXd& x, double y, double w);
  Regression UpdateRegression(LwprReceptiveField& rf, double y, double w);
  void UpdateDistanceMetric(LwprReceptiveField& rf, double w, double e_cv, double e,
                            const Eigen::VectorXd& x);
  void MaybeAddProjection(LwprReceptiveField& rf) const;
  LwprReceptiveField NewField(const Eigen::VectorXd& x, double y,
                              const LwprReceptiveField* like) const;

  int num_inputs_;
  LwprOptions options_;
  Eigen::MatrixXd init_M_;  // upper Cholesky factor of init_D
  std::vector<std::vector<LwprReceptiveField>> fields_;
  std::vector<int> pruned_;    // per output, fields removed so far
  std::vector<long> refused_;  // per output, fields not made at max_fields

  // Scratch of one update, sized once (n = n_in; at most n projections).
  struct Scratch {
    explicit Scratch(int n);
    Eigen::VectorXd x, dx, Dx, xmz, s, e_cv, t, Ps, Pse, Mdx;
    Eigen::MatrixXd xres, dwdM, dJdM, ddwdMdM, ddJ2dMdM, MD;
    std::vector<char> ok;
  };
  Scratch scratch_;
};

// An Lwpr behind the forward model interface: inputs z = [s; a] (the learner's inputs, in
// that order), outputs the next values of the targets. Constant; evaluation allocates
// nothing. Trusts a point (inside the training box) where, for every output, a trustworthy
// field is activated more than w_gen: where the learner would not make a new field.
class LwprModel final : public ForwardModel {
 public:
  static constexpr const char* kKind = "lwpr";

  // The description names the learner's inputs and outputs. Throws cml::Error when the
  // sizes disagree or the description is inconsistent.
  LwprModel(ModelDescription description, Lwpr lwpr);

  const char* kind() const override { return kKind; }
  const Lwpr& lwpr() const { return lwpr_; }
  std::unique_ptr<ModelWorkspace> MakeWorkspace() const override;

  // The confidence bound of each output's prediction (n_y, original units): the standard
  // deviation of the mixture, from each field's leave-one-out error and the spread of
  // their predictions; +inf where no trustworthy field is active. Allocates nothing.
  void Confidence(const Eigen::Ref<const Eigen::VectorXd>& s,
                  const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> bound,
                  ModelWorkspace& ws) const;
  // The largest activation of a trustworthy field, per output (n_y). Allocates nothing.
  void MaxActivation(const Eigen::Ref<const Eigen::VectorXd>& s,
                     const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> w,
                     ModelWorkspace& ws) const;

 private:
  struct Workspace;
  // A trustworthy field as prediction needs it: its local model y = beta0 + slope^T (x - xbar)
  // in closed form, and the indices of its state in the learner.
  struct Field {
    Eigen::VectorXd c, mean_x, slope;
    Eigen::MatrixXd D;
    double beta0;
    double gamma;       // leave-one-out error per unit weight, for the confidence bound
    int projections;    // in use (the last one waits for 2 n samples)
    int output, index;  // lwpr_.fields(output)[index]
  };
  // The base class's call checks for LWPR's own queries; the workspace as LWPR's.
  Workspace& Check(const Eigen::Ref<const Eigen::VectorXd>& s,
                   const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Index result_size,
                   ModelWorkspace& ws, const char* what) const;
  // Normalized inputs of (s, a) into the workspace.
  void Normalize(const Eigen::Ref<const Eigen::VectorXd>& s,
                 const Eigen::Ref<const Eigen::VectorXd>& a, Workspace& ws) const;
  // Output i's normalized prediction at ws.x, and with jacobian its gradient in ws.grad.
  double Mixture(int i, Workspace& ws, bool jacobian) const;
  // The full Jacobian d y / d z (n_y x n_z) into ws.J.
  void FullJacobian(const Eigen::Ref<const Eigen::VectorXd>& s,
                    const Eigen::Ref<const Eigen::VectorXd>& a, Workspace& ws) const;
  void DoPredict(const Eigen::Ref<const Eigen::VectorXd>& s,
                 const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::VectorXd> y,
                 ModelWorkspace& ws) const override;
  void DoJacobianAction(const Eigen::Ref<const Eigen::VectorXd>& s,
                        const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                        ModelWorkspace& ws) const override;
  void DoJacobianState(const Eigen::Ref<const Eigen::VectorXd>& s,
                       const Eigen::Ref<const Eigen::VectorXd>& a, Eigen::Ref<Eigen::MatrixXd> J,
                       ModelWorkspace& ws) const override;
  bool Trusted(const Eigen::Ref<const Eigen::VectorXd>& s,
               const Eigen::Ref<const Eigen::VectorXd>& a, ModelWorkspace& ws) const override;

  Lwpr lwpr_;
  bool diagonal_;                           // diagonal metrics
  std::vector<std::vector<Field>> fields_;  // per output, its trustworthy fields
  int max_projections_ = 1;
};

// An LwprModel of the transitions (z, y) in the rows of Z (N x n_z) and Y (N x n_y) that
// lwpr learned: where the description leaves them empty, the training box is Z's range and
// the noise covariance the mean outer product of the model's residuals on (Z, Y).
LwprModel MakeLwprModel(ModelDescription description, Lwpr lwpr,
                        const Eigen::Ref<const Eigen::MatrixXd>& Z,
                        const Eigen::Ref<const Eigen::MatrixXd>& Y);

}  // namespace cml
