// engine/mrf/uai.cc
// Token-by-token UAI parser that remembers each token's line for its error messages.
#include "engine/mrf/uai.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "engine/io/atomic_file.h"

namespace ul::mrf {
namespace {

class Tokens {
 public:
  Tokens(std::string_view text, std::string name) : text_(text), name_(std::move(name)) {}

  /// Next whitespace-separated token; empty at the end.
  std::string_view Next() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    token_line_ = line_;
    return text_.substr(start, pos_ - start);
  }

  /// The most tokens the rest of the text can hold (each needs a character and a separator):
  /// declared counts are checked against it before anything is allocated by them.
  size_t MaxTokensLeft() const { return (text_.size() - pos_ + 1) / 2; }

  Status Error(const std::string& what) const {
    return Status(ErrorCode::kCorruptData,
                  name_ + ":" + std::to_string(token_line_) + ": " + what);
  }

  /// A non-negative integer < limit named `what`.
  Result<long> Integer(const std::string& what, long limit) {
    const std::string_view tok = Next();
    if (tok.empty()) return Error("file ends where " + what + " was expected");
    const std::string s(tok);
    char* end = nullptr;
    errno = 0;
    const long v = std::strtol(s.c_str(), &end, 10);
    if (errno != 0 || end != s.c_str() + s.size() || v < 0 || v >= limit) {
      return Error("expected " + what + " (an integer in [0, " + std::to_string(limit) +
                   ")), got '" + s + "'");
    }
    return v;
  }

  /// A finite value >= 0.
  Result<double> Value(const std::string& what) {
    const std::string_view tok = Next();
    if (tok.empty()) return Error("file ends where " + what + " was expected");
    const std::string s(tok);
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end != s.c_str() + s.size() || !std::isfinite(v) || v < 0) {
      return Error("expected " + what + " (a finite number >= 0), got '" + s + "'");
    }
    return v;
  }

 private:
  std::string_view text_;
  std::string name_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
};

float CostOf(double potential) {
  if (potential <= 0.0) return kHardCost;
  const double c = -std::log(potential);
  return c > double(kHardCost) ? kHardCost : float(c);
}

}  // namespace

Result<PairwiseModel> ParseUai(std::string_view text, const std::string& name) {
  Tokens tok(text, name);
  const std::string_view header = tok.Next();
  if (header == "BAYES") {
    return Status(ErrorCode::kUnsupported,
                  name + ":1: BAYES networks are not supported; expected MARKOV");
  }
  if (header != "MARKOV") {
    return tok.Error("expected the header 'MARKOV', got '" + std::string(header) + "'");
  }
  constexpr long kMaxCount = 1L << 28;
  UL_ASSIGN_OR_RETURN(const long n, tok.Integer("the number of variables", kMaxCount));
  if (size_t(n) > tok.MaxTokensLeft()) {
    return tok.Error("declares " + std::to_string(n) + " variables, but the rest of the file (" +
                     std::to_string(tok.MaxTokensLeft()) + " tokens at most) cannot hold their cardinalities");
  }
  std::vector<int> card(n);
  int L = 1;
  for (long v = 0; v < n; ++v) {
    UL_ASSIGN_OR_RETURN(const long c, tok.Integer("the cardinality of variable " +
                                                      std::to_string(v), 1L << 12));
    if (c < 1) return tok.Error("variable " + std::to_string(v) + " has cardinality 0");
    card[v] = int(c);
    L = std::max(L, int(c));
  }
  UL_ASSIGN_OR_RETURN(const long f, tok.Integer("the number of factors", kMaxCount));
  if (size_t(f) > tok.MaxTokensLeft() / 2) {
    return tok.Error("declares " + std::to_string(f) + " factors, but the rest of the file (" +
                     std::to_string(tok.MaxTokensLeft()) +
                     " tokens at most) cannot hold their scopes and tables (two tokens each at least)");
  }
  std::vector<std::vector<int>> scopes(f);
  for (long k = 0; k < f; ++k) {
    UL_ASSIGN_OR_RETURN(const long arity, tok.Integer("the scope size of factor " +
                                                          std::to_string(k), kMaxCount));
    if (arity > 2) {
      return Status(ErrorCode::kUnsupported,
                    tok.Error("factor " + std::to_string(k) + " has " + std::to_string(arity) +
                              " variables; only pairwise models (scopes of 0, 1 or 2) are "
                              "supported")
                        .message());
    }
    for (long j = 0; j < arity; ++j) {
      UL_ASSIGN_OR_RETURN(const long v, tok.Integer("a variable of factor " +
                                                        std::to_string(k), n));
      scopes[k].push_back(int(v));
    }
    if (arity == 2 && scopes[k][0] == scopes[k][1]) {
      return tok.Error("factor " + std::to_string(k) + " names variable " +
                       std::to_string(scopes[k][0]) + " twice");
    }
  }

  // The model is dense over L labels: n x L unary costs and an L x L matrix per pairwise factor,
  // however small the factor's own table. Refuse what would not fit rather than allocate it.
  size_t pairwise = 0;
  for (const auto& scope : scopes) pairwise += scope.size() == 2;
  const double bytes = 4.0 * (double(n) * L + double(pairwise) * L * L);
  constexpr double kMaxBytes = 4.0 * (1ull << 30);
  if (bytes > kMaxBytes) {
    char gib[32];
    std::snprintf(gib, sizeof gib, "%.2f", bytes / double(1ull << 30));
    return Status(ErrorCode::kUnsupported,
                  name + ": the model would need " + gib + " GiB (" + std::to_string(n) + " variables x " + std::to_string(L) +
                      " labels, " + std::to_string(pairwise) + " pairwise tables of " +
                      std::to_string(L) + " x " + std::to_string(L) +
                      "); the largest supported is 4 GiB");
  }
  PairwiseModel model(int(n), L);
  for (long v = 0; v < n; ++v) {
    for (int x = card[v]; x < L; ++x) model.unary(int(v))[x] = kHardCost;
  }
  double constant = 0.0;
  std::vector<float> matrix(size_t(L) * L);
  for (long k = 0; k < f; ++k) {
    const auto& scope = scopes[k];
    long expected = 1;
    for (int v : scope) expected *= card[v];
    UL_ASSIGN_OR_RETURN(const long count, tok.Integer("the table size of factor " +
                                                          std::to_string(k), kMaxCount));
    if (count != expected) {
      return tok.Error("factor " + std::to_string(k) + " has " + std::to_string(count) +
                       " entries; its scope needs " + std::to_string(expected));
    }
    const std::string what = "an entry of factor " + std::to_string(k);
    if (scope.empty()) {
      UL_ASSIGN_OR_RETURN(const double p, tok.Value(what));
      constant += CostOf(p);
    } else if (scope.size() == 1) {
      auto u = model.unary(scope[0]);
      for (long x = 0; x < count; ++x) {
        UL_ASSIGN_OR_RETURN(const double p, tok.Value(what));
        u[x] = std::min(kHardCost, u[x] + CostOf(p));
      }
    } else {
      std::fill(matrix.begin(), matrix.end(), kHardCost);
      const int c1 = card[scope[1]];
      for (long x = 0; x < count; ++x) {
        UL_ASSIGN_OR_RETURN(const double p, tok.Value(what));
        matrix[size_t(x / c1) * L + x % c1] = CostOf(p);
      }
      UL_ASSIGN_OR_RETURN(const int id, model.AddMatrix(matrix));
      UL_RETURN_IF_ERROR(model.AddEdge(scope[0], scope[1], id));
    }
  }
  const std::string_view rest = tok.Next();
  if (!rest.empty()) {
    return tok.Error("unexpected '" + std::string(rest) + "' after the last factor table");
  }
  model.set_constant(constant);
  return model;
}

Result<PairwiseModel> ReadUai(const std::filesystem::path& path) {
  UL_ASSIGN_OR_RETURN(const std::string text, io::ReadFile(path));
  return ParseUai(text, path.string());
}

std::string FormatUai(const PairwiseModel& model) {
  const int N = model.num_nodes(), L = model.num_labels();
  std::string out;
  out.reserve(64 + size_t(N) * (8 + 16 * L) + model.num_edges() * (16 + 16 * L * L));
  char buf[64];
  auto value = [&](float cost) {
    const double p = cost >= kHardCost ? 0.0 : std::exp(-double(cost));
    std::snprintf(buf, sizeof(buf), " %.9g", p);
    out += buf;
  };
  out += "MARKOV\n" + std::to_string(N) + "\n";
  for (int i = 0; i < N; ++i) out += (i ? " " : "") + std::to_string(L);
  out += "\n" + std::to_string(size_t(N) + model.num_edges()) + "\n";
  for (int i = 0; i < N; ++i) out += "1 " + std::to_string(i) + "\n";
  for (const Edge& e : model.edges()) {
    out += "2 " + std::to_string(e.s) + " " + std::to_string(e.t) + "\n";
  }
  for (int i = 0; i < N; ++i) {
    out += "\n" + std::to_string(L) + "\n";
    for (float c : model.unary(i)) value(c);
    out += "\n";
  }
  for (const Edge& e : model.edges()) {
    out += "\n" + std::to_string(L * L) + "\n";
    const auto m = model.matrix(e.matrix);
    for (int r = 0; r < L; ++r) {
      for (int c = 0; c < L; ++c) value(m[size_t(r) * L + c]);
      out += "\n";
    }
  }
  return out;
}

Status WriteUai(const PairwiseModel& model, const std::filesystem::path& path) {
  return io::WriteFileAtomic(path, FormatUai(model));
}

}  // namespace ul::mrf
