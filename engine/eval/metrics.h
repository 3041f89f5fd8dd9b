// engine/eval/metrics.h
// Per-class precision, recall and F0.5 = 1.25 P R / (0.25 P + R) from a confusion matrix, the
// matrix normalised both ways (paper Sect. 7, Table 3 and Fig. 8; SPEC section 6), and the
// expected F0.5 of a classifier that draws labels from the class priors (Fig. 9).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

namespace ul::eval {

/// Counts with rows = predicted class, columns = ground-truth class. Normalising each row
/// therefore puts precision on the diagonal (how far a given label can be trusted), normalising
/// each column puts recall there (how much of a true class is found), as SPEC section 1 says.
class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(int num_classes = 0);
  int num_classes() const { return k_; }
  /// Adds `count` observations; both classes in 0..K-1 (checked: a bug otherwise).
  void Add(int predicted, int truth, uint64_t count = 1);
  void Merge(const ConfusionMatrix& other);
  uint64_t at(int predicted, int truth) const { return counts_[Index(predicted, truth)]; }
  uint64_t Support(int truth) const;        ///< column sum: ground-truth instances of the class
  uint64_t Predicted(int predicted) const;  ///< row sum: instances given the label
  uint64_t Total() const;
  /// K x K row-major; each row divided by its sum (rows with no entries stay 0).
  std::vector<double> RowNormalised() const;
  /// K x K row-major; each column divided by its sum (columns with no entries stay 0).
  std::vector<double> ColumnNormalised() const;

 private:
  size_t Index(int predicted, int truth) const;
  int k_ = 0;
  std::vector<uint64_t> counts_;
};

/// F0.5 = (1 + 0.5^2) P R / (0.5^2 P + R) = 1.25 P R / (0.25 P + R); 0 when P = R = 0.
double F05(double precision, double recall);

struct ClassScores {
  double precision = 0.0;  ///< TP / predicted; 0 when the class was never predicted
  double recall = 0.0;     ///< TP / support; 0 when the class is absent from the truth
  double f05 = 0.0;
  uint64_t support = 0;    ///< ground-truth instances
  uint64_t predicted = 0;  ///< instances given this label
  uint64_t true_positives = 0;
};

struct StageScores {
  std::vector<ClassScores> classes;  ///< K entries
  int classes_present = 0;           ///< classes with support > 0
  std::optional<double> mean_f05;    ///< over classes present; none when no class is present
};

StageScores ScoreConfusion(const ConfusionMatrix& confusion);

/// Expected scores of a classifier that ignores its input and draws label k with probability
/// p_k, the share of class k in the scored ground truth (the confusion's column sums). For each
/// class, E[TP_k] = N p_k^2 and E[predicted_k] = N p_k, so precision = recall = p_k and F0.5 = p_k
/// (in expectation, as a ratio of expectations). `classes[k].precision = recall = f05 = p_k`.
StageScores ClassPriorScores(const ConfusionMatrix& confusion);

}  // namespace ul::eval
