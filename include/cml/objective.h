// Convex objectives phi(y) over named variables (a model's outputs, or a state vector),
// with value and gradient. The one kind here is the weighted quadratic error
//   phi(y) = 1/2 sum_i w_i (y_{v(i)} - r_i)^2,   w_i > 0,
// and sums of them (the paper's objective: both wheel velocities to 0). A term names its
// variable; an Objective is the terms resolved once against an ordered list of names, so
// that evaluation is index lookups only and allocates nothing.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <string_view>
#include <vector>

namespace cml {

// One term 1/2 w (y_variable - target)^2.
struct ObjectiveTerm {
  std::string variable;  // name of the variable (an output or state of the model)
  double target = 0.0;   // r, in the variable's units
  double weight = 1.0;   // w > 0, in 1 / (variable's units)^2
};

// A sum of terms by name: what the io layer maps from JSON and the command line parses.
// The same variable may appear in several terms (their sum is again a quadratic).
struct ObjectiveSpec {
  std::vector<ObjectiveTerm> terms;
};

// Parses "name=target[:weight],name=target[:weight],..." (weight 1 when left out; spaces
// around tokens are ignored), e.g. "wheel_left_vel=0:1,wheel_right_vel=0:1". Throws
// cml::Error naming the 1-based column of the first bad character and the expected form.
ObjectiveSpec ParseObjectiveSpec(std::string_view text);

// The spec back as text, in the form ParseObjectiveSpec reads (round trips exactly).
std::string ToString(const ObjectiveSpec& spec);

// The sum of two specs (terms of a, then of b).
ObjectiveSpec operator+(const ObjectiveSpec& a, const ObjectiveSpec& b);

// A spec resolved against an ordered list of variable names. Immutable.
class Objective {
 public:
  // Throws cml::Error for an empty spec, a non-finite target, a weight that is not finite
  // and positive, or a variable not in variables (the message lists the known names).
  Objective(ObjectiveSpec spec, std::vector<std::string> variables);

  const ObjectiveSpec& spec() const { return spec_; }
  const std::vector<std::string>& variables() const { return variables_; }
  int num_variables() const { return static_cast<int>(variables_.size()); }  // n
  int num_terms() const { return static_cast<int>(index_.size()); }
  // Position in variables() of term i's variable.
  int term_index(int i) const { return index_[i]; }

  // phi(y), y (n) in the order of variables(). Allocates nothing.
  double Value(const Eigen::Ref<const Eigen::VectorXd>& y) const;
  // phi(y), and its gradient (n) into grad: grad_j = sum_{i: v(i) = j} w_i (y_j - r_i).
  // Allocates nothing.
  double ValueAndGradient(const Eigen::Ref<const Eigen::VectorXd>& y,
                          Eigen::Ref<Eigen::VectorXd> grad) const;
  // The (constant, diagonal) Hessian's diagonal (n): sum of the weights on each variable.
  Eigen::VectorXd HessianDiagonal() const;

 private:
  ObjectiveSpec spec_;
  std::vector<std::string> variables_;
  std::vector<int> index_;  // per term: its variable's position in variables_
};

// phi_a + phi_b; both must be resolved against the same variables (throws otherwise).
Objective operator+(const Objective& a, const Objective& b);

}  // namespace cml
