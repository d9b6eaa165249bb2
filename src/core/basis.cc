#include "cml/basis.h"

#include <algorithm>
#include <cassert>
#include <climits>
#include <cmath>
#include <map>
#include <set>
#include <utility>

namespace cml {
namespace {

// ---------------------------------------------------------------------------------------
// Specifications: tokens, a syntax tree, its variables resolved against the inputs.

// Characters that end a bare name (a name holding one of them is written in double quotes).
constexpr std::string_view kSpecials = "+*()^:,\" \t\r\n";

enum class TokenKind { kName, kNumber, kSymbol, kEnd };

struct Token {
  TokenKind kind = TokenKind::kEnd;
  std::string text;     // a name (unquoted), the digits of a number, or the symbol
  bool quoted = false;  // a name written in double quotes (never a keyword)
  int column = 0;       // 1-based, of its first character
};

// A node of a specification. Sums and products are flattened (both are associative in
// their features and their order).
struct SpecNode {
  enum class Kind { kPoly, kTrig, kFactor, kSum, kProduct };
  Kind kind = Kind::kPoly;
  int column = 0;
  // kPoly, kTrig: the variables (empty for poly over every input), their columns, and D or K.
  bool all_inputs = false;
  std::vector<std::string> vars;
  std::vector<int> var_columns;
  std::vector<int> var_inputs;  // resolved: indices into the inputs
  int order = 0;
  // kFactor: one factor of one variable (vars[0]).
  FactorKind factor = FactorKind::kPower;
  int frequency = 1;
  int power = 1;
  // kSum, kProduct
  std::vector<SpecNode> children;
};

[[noreturn]] void Fail(std::string_view spec, int column, const std::string& what) {
  std::string message = "basis " + Quoted(spec);
  if (column > 0) message += ", column " + std::to_string(column);
  throw BasisError(message + ": " + what, column);
}

std::string TokenText(const Token& t) {
  switch (t.kind) {
    case TokenKind::kEnd:
      return "the end";
    case TokenKind::kName:
      return (t.quoted ? "name " : "") + Quoted(t.text);
    default:
      return Quoted(t.text);
  }
}

std::vector<Token> Tokenize(std::string_view spec) {
  std::vector<Token> tokens;
  std::size_t i = 0;
  while (i < spec.size()) {
    const char c = spec[i];
    const int column = static_cast<int>(i) + 1;
    if (c == ' ' || c == '\t' || c == '\r' || c == '\n') {
      ++i;
    } else if (c == '"') {
      // A quoted name runs to the next double quote.
      const std::size_t close = spec.find('"', i + 1);
      if (close == std::string_view::npos) Fail(spec, column, "a quoted name is not closed");
      if (close == i + 1) Fail(spec, column, "a quoted name is empty");
      tokens.push_back(
          {TokenKind::kName, std::string(spec.substr(i + 1, close - i - 1)), true, column});
      i = close + 1;
    } else if (kSpecials.find(c) != std::string_view::npos) {
      tokens.push_back({TokenKind::kSymbol, std::string(1, c), false, column});
      ++i;
    } else {
      std::size_t end = i;
      while (end < spec.size() && kSpecials.find(spec[end]) == std::string_view::npos) ++end;
      std::string text(spec.substr(i, end - i));
      const bool digits =
          std::all_of(text.begin(), text.end(), [](char d) { return d >= '0' && d <= '9'; });
      tokens.push_back(
          {digits ? TokenKind::kNumber : TokenKind::kName, std::move(text), false, column});
      i = end;
    }
  }
  tokens.push_back({TokenKind::kEnd, "", false, static_cast<int>(spec.size()) + 1});
  return tokens;
}

class Parser {
 public:
  explicit Parser(std::string_view spec) : spec_(spec), tokens_(Tokenize(spec)) {}

  SpecNode Parse() {
    if (tokens_.front().kind == TokenKind::kEnd) Fail(spec_, 0, "the specification is empty");
    SpecNode node = Sum();
    if (Peek().kind != TokenKind::kEnd) {
      Fail(spec_, Peek().column, "expected '+', '*' or the end, got " + TokenText(Peek()));
    }
    return node;
  }

 private:
  const Token& Peek(int ahead = 0) const {
    return tokens_[std::min(pos_ + ahead, tokens_.size() - 1)];
  }
  bool IsSymbol(const Token& t, char c) const {
    return t.kind == TokenKind::kSymbol && t.text[0] == c;
  }
  bool IsKeyword(const Token& t, std::string_view word) const {
    return t.kind == TokenKind::kName && !t.quoted && t.text == word;
  }
  const Token& Expect(char c, const std::string& after) {
    if (!IsSymbol(Peek(), c)) {
      Fail(spec_, Peek().column,
           std::string("expected '") + c + "'" + (after.empty() ? "" : " " + after) + ", got " +
               TokenText(Peek()));
    }
    return tokens_[pos_++];
  }
  // A whole number in [low, high], what it is named in the message.
  int Number(int low, int high, const char* what) {
    const Token& t = Peek();
    if (t.kind != TokenKind::kNumber) {
      Fail(spec_, t.column, std::string("expected ") + what + ", got " + TokenText(t));
    }
    const long value = t.text.size() > 9 ? LONG_MAX : std::stol(t.text);
    if (value < low || value > high) {
      Fail(spec_, t.column,
           std::string(what) + " out of range: expected " + std::to_string(low) + " to " +
               std::to_string(high) + ", got " + Printable(t.text));
    }
    ++pos_;
    return static_cast<int>(value);
  }
  std::string Name(SpecNode& node) {
    const Token& t = Peek();
    if (t.kind != TokenKind::kName) {
      Fail(spec_, t.column, "expected a variable name, got " + TokenText(t));
    }
    node.var_columns.push_back(t.column);
    ++pos_;
    return t.text;
  }

  SpecNode Sum() {
    SpecNode first = Product();
    if (!IsSymbol(Peek(), '+')) return first;
    SpecNode sum;
    sum.kind = SpecNode::Kind::kSum;
    sum.column = first.column;
    sum.children.push_back(std::move(first));
    while (IsSymbol(Peek(), '+')) {
      ++pos_;
      sum.children.push_back(Product());
    }
    return sum;
  }

  SpecNode Product() {
    SpecNode first = Primary();
    if (!IsSymbol(Peek(), '*')) return first;
    SpecNode product;
    product.kind = SpecNode::Kind::kProduct;
    product.column = first.column;
    product.children.push_back(std::move(first));
    while (IsSymbol(Peek(), '*')) {
      ++pos_;
      product.children.push_back(Primary());
    }
    return product;
  }

  SpecNode Primary() {
    const Token& t = Peek();
    SpecNode node;
    node.column = t.column;
    if (IsSymbol(t, '(')) {
      ++pos_;
      node = Sum();
      Expect(')', "to close the '(' of column " + std::to_string(t.column));
      return node;
    }
    // poly[(vars)]:D and trig(vars):K
    const bool poly = IsKeyword(t, "poly") && (IsSymbol(Peek(1), ':') || IsSymbol(Peek(1), '('));
    const bool trig = IsKeyword(t, "trig") && IsSymbol(Peek(1), '(');
    if (IsKeyword(t, "trig") && IsSymbol(Peek(1), ':')) {
      Fail(spec_, Peek(1).column,
           "expected '(' and the variables after trig (trig(v1,v2,...):K), got ':'");
    }
    if (poly || trig) {
      ++pos_;
      node.kind = poly ? SpecNode::Kind::kPoly : SpecNode::Kind::kTrig;
      node.all_inputs = poly && IsSymbol(Peek(), ':');
      if (!node.all_inputs) {
        Expect('(', "");
        node.vars.push_back(Name(node));
        while (IsSymbol(Peek(), ',')) {
          ++pos_;
          node.vars.push_back(Name(node));
        }
        Expect(')', "after the variables");
      }
      Expect(':', poly ? "and a degree after poly" : "and a frequency after trig(...)");
      node.order = poly ? Number(1, kMaxBasisDegree, "a degree")
                        : Number(1, kMaxBasisFrequency, "a frequency");
      return node;
    }
    // One factor: sin([f*]v)[^p], cos([f*]v)[^p], v[^p].
    node.kind = SpecNode::Kind::kFactor;
    if ((IsKeyword(t, "sin") || IsKeyword(t, "cos")) && IsSymbol(Peek(1), '(')) {
      node.factor = t.text == "sin" ? FactorKind::kSin : FactorKind::kCos;
      pos_ += 2;
      if (Peek().kind == TokenKind::kNumber && IsSymbol(Peek(1), '*')) {
        node.frequency = Number(1, kMaxBasisFrequency, "a frequency");
        ++pos_;
      }
      node.vars.push_back(Name(node));
      Expect(')', "after the variable");
    } else if (t.kind == TokenKind::kName) {
      if (!t.quoted && IsSymbol(Peek(1), '(')) {
        Fail(spec_, t.column,
             "unknown function " + Quoted(t.text) + ": expected poly, trig, sin or cos");
      }
      node.vars.push_back(Name(node));
    } else {
      Fail(spec_, t.column,
           "expected poly, trig, a variable, sin(...), cos(...) or '(', got " + TokenText(t));
    }
    if (IsSymbol(Peek(), '^')) {
      ++pos_;
      node.power = Number(1, kMaxBasisDegree, "a power");
    }
    return node;
  }

  std::string_view spec_;
  std::vector<Token> tokens_;
  std::size_t pos_ = 0;
};

// Resolves every variable to its input index, in place; lists sorted into z order.
void Resolve(std::string_view spec, const std::vector<std::string>& inputs, SpecNode& node) {
  for (std::size_t v = 0; v < node.vars.size(); ++v) {
    const auto it = std::find(inputs.begin(), inputs.end(), node.vars[v]);
    if (it == inputs.end()) {
      Fail(spec, node.var_columns[v],
           "unknown variable " + Quoted(node.vars[v]) + " (the inputs are " + JoinNames(inputs) +
               ")");
    }
    const int j = static_cast<int>(it - inputs.begin());
    if (std::find(node.var_inputs.begin(), node.var_inputs.end(), j) != node.var_inputs.end()) {
      Fail(spec, node.var_columns[v], "variable " + Quoted(node.vars[v]) + " appears twice");
    }
    node.var_inputs.push_back(j);
  }
  std::sort(node.var_inputs.begin(), node.var_inputs.end());
  for (SpecNode& child : node.children) Resolve(spec, inputs, child);
}

// A name as a specification writes it: in double quotes when it would not read back bare.
std::string SpecName(const std::string& name) {
  const bool digits =
      std::all_of(name.begin(), name.end(), [](char d) { return d >= '0' && d <= '9'; });
  const bool bare = !name.empty() && !digits &&
                    name.find_first_of(kSpecials) == std::string::npos && name != "poly" &&
                    name != "trig" && name != "sin" && name != "cos";
  return bare ? name : "\"" + name + "\"";
}

// A factor's text; quote: names as a specification writes them, else as they are.
std::string FactorText(FactorKind kind, int frequency, int power, const std::string& var,
                       bool quote = true) {
  const std::string name = quote ? SpecName(var) : var;
  std::string text;
  if (kind == FactorKind::kPower) {
    text = name;
  } else {
    text = kind == FactorKind::kSin ? "sin(" : "cos(";
    if (frequency != 1) text += std::to_string(frequency) + "*";
    text += name + ")";
  }
  if (power > 1) text += "^" + std::to_string(power);
  return text;
}

// The canonical text of a resolved node.
std::string Print(const SpecNode& node, const std::vector<std::string>& inputs) {
  const auto var_list = [&] {
    std::string list = "(";
    for (std::size_t v = 0; v < node.var_inputs.size(); ++v) {
      list += (v > 0 ? "," : "") + SpecName(inputs[node.var_inputs[v]]);
    }
    return list + ")";
  };
  switch (node.kind) {
    case SpecNode::Kind::kPoly:
      return "poly" + (node.all_inputs ? std::string() : var_list()) + ":" +
             std::to_string(node.order);
    case SpecNode::Kind::kTrig:
      return "trig" + var_list() + ":" + std::to_string(node.order);
    case SpecNode::Kind::kFactor:
      return FactorText(node.factor, node.frequency, node.power, inputs[node.var_inputs[0]]);
    case SpecNode::Kind::kSum: {
      std::string text;
      for (const SpecNode& child : node.children) {
        text += (text.empty() ? "" : " + ") + Print(child, inputs);
      }
      return text;
    }
    case SpecNode::Kind::kProduct: {
      std::string text;
      for (const SpecNode& child : node.children) {
        const std::string part = Print(child, inputs);
        text += (text.empty() ? "" : "*") +
                (child.kind == SpecNode::Kind::kSum ? "(" + part + ")" : part);
      }
      return text;
    }
  }
  return "";
}

// The node over the kept inputs (kept[j] the new index of input j, -1 when left out), or
// false when nothing of it is left.
bool RestrictNode(SpecNode& node, const std::vector<int>& kept) {
  if (node.kind == SpecNode::Kind::kSum || node.kind == SpecNode::Kind::kProduct) {
    std::vector<SpecNode> children;
    for (SpecNode& child : node.children) {
      if (RestrictNode(child, kept)) {
        children.push_back(std::move(child));
      } else if (node.kind == SpecNode::Kind::kProduct) {
        return false;  // a product with an empty factor library is empty
      }
    }
    if (children.empty()) return false;
    if (children.size() == 1) {
      SpecNode only = std::move(children.front());
      node = std::move(only);
    } else {
      node.children = std::move(children);
    }
    return true;
  }
  std::vector<int> inputs;
  for (const int j : node.var_inputs) {
    if (kept[j] >= 0) inputs.push_back(kept[j]);
  }
  node.var_inputs = std::move(inputs);
  return node.all_inputs || !node.var_inputs.empty();
}

// ---------------------------------------------------------------------------------------
// Features: sorted factor lists, libraries of them with duplicates kept once.

using Feature = std::vector<BasisFactor>;

bool FactorBefore(const BasisFactor& a, const BasisFactor& b) {
  if (a.input != b.input) return a.input < b.input;
  if (a.kind != b.kind) return a.kind < b.kind;
  return a.frequency < b.frequency;
}

std::vector<int> KeyOf(const Feature& f) {
  std::vector<int> key;
  key.reserve(4 * f.size());
  for (const BasisFactor& g : f) {
    key.insert(key.end(), {g.input, static_cast<int>(g.kind), g.frequency, g.power});
  }
  return key;
}

struct Library {
  std::vector<Feature> features;
  std::map<std::vector<int>, int> index;

  void Add(Feature f) {
    if (index.emplace(KeyOf(f), static_cast<int>(features.size())).second) {
      features.push_back(std::move(f));
    }
  }
};

// a*b: the factors merged in order, equal functions into one power.
Feature Multiply(const Feature& a, const Feature& b, std::string_view spec, int column) {
  Feature out;
  out.reserve(a.size() + b.size());
  std::size_t i = 0, j = 0;
  while (i < a.size() || j < b.size()) {
    if (j == b.size() || (i < a.size() && FactorBefore(a[i], b[j]))) {
      out.push_back(a[i++]);
    } else if (i == a.size() || FactorBefore(b[j], a[i])) {
      out.push_back(b[j++]);
    } else {
      BasisFactor g = a[i++];
      g.power += b[j++].power;
      if (g.power > kMaxBasisDegree) {
        Fail(spec, column,
             "a product has a power above " + std::to_string(kMaxBasisDegree) + " of one factor");
      }
      out.push_back(g);
    }
  }
  return out;
}

void CheckSize(std::size_t count, std::string_view spec, int column, const char* what) {
  if (count > static_cast<std::size_t>(kMaxBasisFeatures)) {
    Fail(spec, column,
         std::string(what) + " more than " + std::to_string(kMaxBasisFeatures) + " features");
  }
}

// All monomials of degree 1..d of the inputs in `vars` (z order), degree by degree, each
// degree lexicographically (scikit-learn's combinations_with_replacement order).
void AddMonomials(const std::vector<int>& vars, int d, Library& lib, std::string_view spec,
                  int column) {
  // C(n + d, d) - 1 monomials, counted with a cap before any is made.
  const int n = static_cast<int>(vars.size());
  double count = 1;
  for (int i = 1; i <= d; ++i) count = count * (n + i) / i;
  if (count - 1 > kMaxBasisFeatures) {
    Fail(spec, column,
         "poly of degree " + std::to_string(d) + " over " + std::to_string(n) + " inputs has " +
             "more than " + std::to_string(kMaxBasisFeatures) + " features");
  }
  // Index multisets i1 <= ... <= id over positions in vars; a degree-d one is its
  // degree-(d-1) prefix and one more position.
  std::vector<std::vector<int>> combos;
  combos.reserve(static_cast<std::size_t>(count));
  for (int v = 0; v < n; ++v) combos.push_back({v});
  std::size_t begin = 0;
  for (int degree = 2; degree <= d; ++degree) {
    const std::size_t end = combos.size();
    for (std::size_t m = begin; m < end; ++m) {
      for (int v = combos[m].back(); v < n; ++v) {
        std::vector<int> c = combos[m];
        c.push_back(v);
        combos.push_back(std::move(c));
      }
    }
    begin = end;
  }
  for (const std::vector<int>& c : combos) {
    Feature f;
    for (const int v : c) {
      if (!f.empty() && f.back().input == vars[v]) {
        ++f.back().power;
      } else {
        f.push_back({vars[v], FactorKind::kPower, 1, 1, -1});
      }
    }
    lib.Add(std::move(f));
  }
}

Library Generate(const SpecNode& node, int num_inputs, std::string_view spec) {
  Library lib;
  switch (node.kind) {
    case SpecNode::Kind::kPoly: {
      std::vector<int> vars = node.var_inputs;
      if (node.all_inputs) {
        vars.resize(num_inputs);
        for (int j = 0; j < num_inputs; ++j) vars[j] = j;
      }
      AddMonomials(vars, node.order, lib, spec, node.column);
      break;
    }
    case SpecNode::Kind::kTrig:
      CheckSize(2 * node.var_inputs.size() * node.order, spec, node.column, "trig has");
      for (const int j : node.var_inputs) {
        for (int k = 1; k <= node.order; ++k) {
          lib.Add({{j, FactorKind::kSin, k, 1, -1}});
          lib.Add({{j, FactorKind::kCos, k, 1, -1}});
        }
      }
      break;
    case SpecNode::Kind::kFactor:
      lib.Add({{node.var_inputs[0], node.factor,
                node.factor == FactorKind::kPower ? 1 : node.frequency, node.power, -1}});
      break;
    case SpecNode::Kind::kSum:
      for (const SpecNode& child : node.children) {
        for (Feature& f : Generate(child, num_inputs, spec).features) lib.Add(std::move(f));
        CheckSize(lib.features.size(), spec, node.column, "the union has");
      }
      break;
    case SpecNode::Kind::kProduct: {
      lib = Generate(node.children[0], num_inputs, spec);
      for (std::size_t c = 1; c < node.children.size(); ++c) {
        const Library right = Generate(node.children[c], num_inputs, spec);
        const double products =
            static_cast<double>(lib.features.size()) * static_cast<double>(right.features.size());
        if (products > 10.0 * kMaxBasisFeatures) {
          Fail(spec, node.children[c].column,
               "the product makes " + std::to_string(static_cast<long long>(products)) +
                   " products, more than " + std::to_string(10L * kMaxBasisFeatures));
        }
        Library product;
        for (const Feature& a : lib.features) {
          for (const Feature& b : right.features) {
            product.Add(Multiply(a, b, spec, node.children[c].column));
          }
          CheckSize(product.features.size(), spec, node.column, "the product has");
        }
        lib = std::move(product);
      }
      break;
    }
  }
  return lib;
}

SpecNode ParseResolved(std::string_view spec, const std::vector<std::string>& inputs) {
  SpecNode node = Parser(spec).Parse();
  Resolve(spec, inputs, node);
  return node;
}

void CheckInputNames(const std::vector<std::string>& names) {
  if (names.empty()) throw Error("basis: expected at least one input, got none");
  std::set<std::string> seen;
  for (const auto& name : names) {
    if (name.empty()) throw Error("basis: an input name is empty");
    if (!seen.insert(name).second) throw Error("basis: input " + Quoted(name) + " appears twice");
  }
}

// Marks "no single atom" in atom_: the feature is the product of its factor values.
constexpr int kNoAtom = INT_MIN;

}  // namespace

// Everything a library is made of before its evaluation plan.
struct Basis::Built {
  std::vector<std::string> inputs;
  std::string spec;
  std::vector<Feature> features;
};

void CheckBasisSyntax(std::string_view spec) { Parser(spec).Parse(); }

std::string PolynomialSpec(int degree) { return "poly:" + std::to_string(degree); }

std::string SpecVariable(const std::string& name) { return SpecName(name); }

Basis::Basis(std::vector<std::string> input_names, int degree)
    : Basis([&] {
        if (degree < 1) {
          throw Error("polynomial basis: expected degree >= 1, got " + std::to_string(degree));
        }
        return Basis(std::move(input_names), PolynomialSpec(degree));
      }()) {}

Basis::Basis(std::vector<std::string> input_names, std::string_view spec)
    : Basis([&] {
        CheckInputNames(input_names);
        const SpecNode node = ParseResolved(spec, input_names);
        Built built{std::move(input_names), "", {}};
        built.spec = Print(node, built.inputs);
        built.features = Generate(node, static_cast<int>(built.inputs.size()), spec).features;
        return built;
      }()) {}

Basis::Basis(Built built) : input_names_(std::move(built.inputs)), spec_(std::move(built.spec)) {
  const int n = num_inputs();
  const int k = static_cast<int>(built.features.size());
  if (k == 0) Fail(spec_, 0, "the library has no feature");
  if (spec_.rfind("poly:", 0) == 0 && spec_.find_first_of(" *+(") == std::string::npos) {
    degree_ = std::stoi(spec_.substr(5));
  }

  // Factors, their trigonometric slots (one per input and frequency, in order of first
  // use), and the exponents of the power factors.
  std::map<std::pair<int, int>, int> slot_of;
  powers_ = Eigen::MatrixXi::Zero(k, n);
  term_begin_.assign(1, 0);
  for (int m = 0; m < k; ++m) {
    for (BasisFactor g : built.features[m]) {
      if (g.kind == FactorKind::kPower) {
        powers_(m, g.input) = g.power;
      } else {
        const auto [it, added] = slot_of.emplace(std::make_pair(g.input, g.frequency), num_slots_);
        if (added) {
          ++num_slots_;
          slot_input_.push_back(g.input);
          slot_frequency_.push_back(g.frequency);
        }
        g.slot = it->second;
      }
      term_.push_back(g);
    }
    term_begin_.push_back(static_cast<int>(term_.size()));
  }

  // Evaluation plan: each feature as an earlier one times one atom (a power-1 factor value)
  // where its atoms less the last are a feature, as monomials always are.
  const auto atom_of = [&](const BasisFactor& g) {
    if (g.kind == FactorKind::kPower) return g.input;
    return -1 - (2 * g.slot + (g.kind == FactorKind::kCos ? 1 : 0));
  };
  std::map<std::vector<int>, int> feature_of_atoms;
  std::vector<std::vector<int>> atoms(k);
  for (int m = 0; m < k; ++m) {
    for (int t = term_begin_[m]; t < term_begin_[m + 1]; ++t) {
      atoms[m].insert(atoms[m].end(), term_[t].power, atom_of(term_[t]));
    }
    feature_of_atoms.emplace(atoms[m], m);
  }
  parent_.assign(k, -1);
  atom_.assign(k, kNoAtom);
  for (int m = 0; m < k; ++m) {
    if (atoms[m].size() == 1) {
      atom_[m] = atoms[m][0];
      continue;
    }
    const std::vector<int> prefix(atoms[m].begin(), atoms[m].end() - 1);
    const auto it = feature_of_atoms.find(prefix);
    if (it != feature_of_atoms.end() && it->second < m) {
      parent_[m] = it->second;
      atom_[m] = atoms[m].back();
    }
  }
}

std::vector<std::string> Basis::feature_names() const {
  std::vector<std::string> names;
  names.reserve(num_features());
  for (int m = 0; m < num_features(); ++m) names.push_back(feature_name(m));
  return names;
}

std::string Basis::FeatureText(int m, bool quote) const {
  std::string name;
  for (int t = term_begin_[m]; t < term_begin_[m + 1]; ++t) {
    const BasisFactor& g = term_[t];
    if (!name.empty()) name += "*";
    name += FactorText(g.kind, g.frequency, g.power, input_names_[g.input], quote);
  }
  return name;
}

std::string Basis::feature_name(int m) const { return FeatureText(m, false); }
std::string Basis::feature_spec(int m) const { return FeatureText(m, true); }

bool Basis::UsesInput(int m, int j) const {
  for (int t = term_begin_[m]; t < term_begin_[m + 1]; ++t) {
    if (term_[t].input == j) return true;
  }
  return false;
}

void Basis::FillScratch(const Eigen::Ref<const Eigen::VectorXd>& z,
                        Eigen::Ref<Eigen::VectorXd> scratch) const {
  assert(z.size() == num_inputs() && scratch.size() == scratch_size());
  FillSlots(z, scratch.data());
}

void Basis::FillSlots(const Eigen::Ref<const Eigen::VectorXd>& z, double* scratch) const {
  for (int s = 0; s < num_slots_; ++s) {
    const double x = slot_frequency_[s] * z[slot_input_[s]];
    scratch[2 * static_cast<std::size_t>(s)] = std::sin(x);
    scratch[2 * static_cast<std::size_t>(s) + 1] = std::cos(x);
  }
}

void Basis::Evaluate(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::VectorXd> psi,
                     Eigen::Ref<Eigen::VectorXd> scratch) const {
  EvaluateInto(z, psi, scratch);
}

void Basis::EvaluateInto(const Eigen::Ref<const Eigen::VectorXd>& z,
                         Eigen::Ref<Eigen::VectorXd>& psi,
                         Eigen::Ref<Eigen::VectorXd>& scratch) const {
  assert(z.size() == num_inputs() && psi.size() == num_features() &&
         scratch.size() == scratch_size());
  if (num_slots_ > 0) FillSlots(z, scratch.data());
  // Most features are an earlier one times one atom: one multiply each.
  for (int m = 0; m < num_features(); ++m) {
    const int a = atom_[m];
    if (a == kNoAtom) {
      double v = FactorValue(term_[term_begin_[m]], z, scratch);
      for (int t = term_begin_[m] + 1; t < term_begin_[m + 1]; ++t) {
        v *= FactorValue(term_[t], z, scratch);
      }
      psi[m] = v;
    } else {
      const double atom = a >= 0 ? z[a] : scratch[-1 - a];
      psi[m] = parent_[m] < 0 ? atom : psi[parent_[m]] * atom;
    }
  }
}

void Basis::Evaluate(const Eigen::Ref<const Eigen::VectorXd>& z,
                     Eigen::Ref<Eigen::VectorXd> psi) const {
  Eigen::VectorXd values(scratch_size());
  Eigen::Ref<Eigen::VectorXd> scratch(values);
  EvaluateInto(z, psi, scratch);
}

void Basis::EvaluateRows(const Eigen::Ref<const Eigen::MatrixXd>& Z,
                         Eigen::Ref<Eigen::MatrixXd> Psi) const {
  assert(Z.cols() == num_inputs() && Psi.rows() == Z.rows() && Psi.cols() == num_features());
  // The trigonometric columns of the block, each entry as FillScratch computes it.
  Eigen::MatrixXd S(Z.rows(), scratch_size());
  for (int s = 0; s < num_slots_; ++s) {
    const double f = slot_frequency_[s];
    const auto column = Z.col(slot_input_[s]);
    S.col(Eigen::Index{2} * s) = column.unaryExpr([f](double x) { return std::sin(f * x); });
    S.col(Eigen::Index{2} * s + 1) = column.unaryExpr([f](double x) { return std::cos(f * x); });
  }
  // An atom's column: an input's, or a trigonometric one.
  using Column = Eigen::Map<const Eigen::VectorXd>;
  const auto column_of = [&](int atom) {
    return Column(atom >= 0 ? Z.col(atom).data() : S.col(-1 - atom).data(), Z.rows());
  };
  // Column by column, so that every operation runs down contiguous memory.
  Eigen::MatrixXd power(Z.rows(), 1);
  auto column = power.col(0);
  for (int m = 0; m < num_features(); ++m) {
    const int a = atom_[m];
    if (a == kNoAtom) {
      // The product of the factor values, left to right, each a power by repeated products.
      for (int t = term_begin_[m]; t < term_begin_[m + 1]; ++t) {
        const BasisFactor& g = term_[t];
        const Column base =
            column_of(g.kind == FactorKind::kPower
                          ? g.input
                          : -1 - (2 * g.slot + (g.kind == FactorKind::kCos ? 1 : 0)));
        column = base;
        for (int p = 1; p < g.power; ++p) column = column.cwiseProduct(base);
        if (t == term_begin_[m]) {
          Psi.col(m) = column;
        } else {
          Psi.col(m) = Psi.col(m).cwiseProduct(column);
        }
      }
      continue;
    }
    if (parent_[m] < 0) {
      Psi.col(m) = column_of(a);
    } else {
      Psi.col(m) = Psi.col(parent_[m]).cwiseProduct(column_of(a));
    }
  }
}

void Basis::Jacobian(const Eigen::Ref<const Eigen::VectorXd>& z,
                     Eigen::Ref<Eigen::MatrixXd> dpsi_dz,
                     Eigen::Ref<Eigen::VectorXd> scratch) const {
  JacobianInto(z, dpsi_dz, scratch);
}

void Basis::JacobianInto(const Eigen::Ref<const Eigen::VectorXd>& z,
                         Eigen::Ref<Eigen::MatrixXd>& dpsi_dz,
                         Eigen::Ref<Eigen::VectorXd>& scratch) const {
  assert(z.size() == num_inputs() && dpsi_dz.rows() == num_features() &&
         dpsi_dz.cols() == num_inputs() && scratch.size() == scratch_size());
  if (num_slots_ > 0) FillSlots(z, scratch.data());
  dpsi_dz.setZero();
  for (int m = 0; m < num_features(); ++m) {
    const int begin = term_begin_[m], end = term_begin_[m + 1];
    // The product rule: each factor's derivative times the other factors, in order; a
    // second factor of the same input adds to the first's term.
    for (int t = begin; t < end; ++t) {
      const int j = term_[t].input;
      double d = FactorDerivative(term_[t], z, scratch);
      for (int u = begin; u < end; ++u) {
        if (u != t) d *= FactorValue(term_[u], z, scratch);
      }
      if (t > begin && term_[t - 1].input == j) {
        dpsi_dz(m, j) += d;
      } else {
        dpsi_dz(m, j) = d;
      }
    }
  }
}

void Basis::Jacobian(const Eigen::Ref<const Eigen::VectorXd>& z,
                     Eigen::Ref<Eigen::MatrixXd> dpsi_dz) const {
  Eigen::VectorXd values(scratch_size());
  Eigen::Ref<Eigen::VectorXd> scratch(values);
  JacobianInto(z, dpsi_dz, scratch);
}

int Basis::FindFeature(const Eigen::Ref<const Eigen::VectorXi>& exponents) const {
  if (exponents.size() != num_inputs()) return -1;
  for (int m = 0; m < num_features(); ++m) {
    bool monomial = true;
    for (int t = term_begin_[m]; t < term_begin_[m + 1]; ++t) {
      monomial = monomial && term_[t].kind == FactorKind::kPower;
    }
    if (monomial && powers_.row(m).transpose() == exponents) return m;
  }
  return -1;
}

int Basis::FindFeature(std::string_view name) const {
  for (int m = 0; m < num_features(); ++m) {
    if (feature_name(m) == name) return m;
  }
  return -1;
}

Basis Basis::Restrict(const std::vector<int>& kept_inputs, std::vector<int>* feature_index) const {
  std::vector<int> kept(num_inputs(), -1);
  std::vector<std::string> names;
  for (std::size_t i = 0; i < kept_inputs.size(); ++i) {
    assert(kept_inputs[i] >= 0 && kept_inputs[i] < num_inputs());
    assert(i == 0 || kept_inputs[i] > kept_inputs[i - 1]);
    kept[kept_inputs[i]] = static_cast<int>(i);
    names.push_back(input_names_[kept_inputs[i]]);
  }
  SpecNode node = ParseResolved(spec_, input_names_);
  if (names.empty() || !RestrictNode(node, kept)) {
    Fail(spec_, 0, "the library has no feature over the inputs kept (" + JoinNames(names) + ")");
  }
  Basis restricted(names, Print(node, names));
  // Each kept feature by its name, the same over either input list.
  if (feature_index != nullptr) {
    std::map<std::string, int> index_of;
    for (int m = 0; m < num_features(); ++m) index_of.emplace(feature_name(m), m);
    feature_index->clear();
    for (int m = 0; m < restricted.num_features(); ++m) {
      const auto it = index_of.find(restricted.feature_name(m));
      assert(it != index_of.end());
      feature_index->push_back(it->second);
    }
  }
  return restricted;
}

Basis Basis::Extend(const std::vector<std::string>& features) const {
  std::set<std::string> have;
  for (int m = 0; m < num_features(); ++m) have.insert(feature_name(m));
  std::string spec = spec_;
  for (const std::string& feature : features) {
    // Each must be one feature; it is added under its own (canonical) name.
    const Basis one(input_names_, feature);
    if (one.num_features() != 1) {
      Fail(feature, 0,
           "expected one feature, got " + std::to_string(one.num_features()) + " features");
    }
    if (have.insert(one.feature_name(0)).second) spec += " + " + one.feature_spec(0);
  }
  return Basis(input_names_, spec);
}

}  // namespace cml
