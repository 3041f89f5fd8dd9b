// engine/eval/metrics.cc
// Precision / recall / F0.5 from confusion counts (paper Table 3, Fig. 9).
#include "engine/eval/metrics.h"

#include "engine/status.h"

namespace ul::eval {

ConfusionMatrix::ConfusionMatrix(int num_classes)
    : k_(num_classes), counts_(static_cast<size_t>(num_classes) * num_classes, 0) {
  UL_CHECK(num_classes >= 0);
}

size_t ConfusionMatrix::Index(int predicted, int truth) const {
  UL_CHECK(predicted >= 0 && predicted < k_ && truth >= 0 && truth < k_);
  return static_cast<size_t>(predicted) * k_ + truth;
}

void ConfusionMatrix::Add(int predicted, int truth, uint64_t count) {
  counts_[Index(predicted, truth)] += count;
}

void ConfusionMatrix::Merge(const ConfusionMatrix& other) {
  UL_CHECK(other.k_ == k_);
  for (size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
}

uint64_t ConfusionMatrix::Support(int truth) const {
  uint64_t sum = 0;
  for (int p = 0; p < k_; ++p) sum += at(p, truth);
  return sum;
}

uint64_t ConfusionMatrix::Predicted(int predicted) const {
  uint64_t sum = 0;
  for (int t = 0; t < k_; ++t) sum += at(predicted, t);
  return sum;
}

uint64_t ConfusionMatrix::Total() const {
  uint64_t sum = 0;
  for (uint64_t c : counts_) sum += c;
  return sum;
}

std::vector<double> ConfusionMatrix::RowNormalised() const {
  std::vector<double> out(counts_.size(), 0.0);
  for (int p = 0; p < k_; ++p) {
    const uint64_t row = Predicted(p);
    if (row == 0) continue;
    for (int t = 0; t < k_; ++t) {
      out[Index(p, t)] = static_cast<double>(at(p, t)) / static_cast<double>(row);
    }
  }
  return out;
}

std::vector<double> ConfusionMatrix::ColumnNormalised() const {
  std::vector<double> out(counts_.size(), 0.0);
  for (int t = 0; t < k_; ++t) {
    const uint64_t column = Support(t);
    if (column == 0) continue;
    for (int p = 0; p < k_; ++p) {
      out[Index(p, t)] = static_cast<double>(at(p, t)) / static_cast<double>(column);
    }
  }
  return out;
}

double F05(double precision, double recall) {
  const double denominator = 0.25 * precision + recall;
  return denominator > 0.0 ? 1.25 * precision * recall / denominator : 0.0;
}

namespace {
void FinishMean(StageScores* scores) {
  double sum = 0.0;
  for (const auto& c : scores->classes) {
    if (c.support == 0) continue;
    ++scores->classes_present;
    sum += c.f05;
  }
  if (scores->classes_present > 0) scores->mean_f05 = sum / scores->classes_present;
}
}  // namespace

StageScores ScoreConfusion(const ConfusionMatrix& confusion) {
  StageScores scores;
  const int k = confusion.num_classes();
  scores.classes.resize(static_cast<size_t>(k));
  for (int c = 0; c < k; ++c) {
    ClassScores& s = scores.classes[static_cast<size_t>(c)];
    s.true_positives = confusion.at(c, c);
    s.support = confusion.Support(c);
    s.predicted = confusion.Predicted(c);
    if (s.predicted > 0) s.precision = static_cast<double>(s.true_positives) / s.predicted;
    if (s.support > 0) s.recall = static_cast<double>(s.true_positives) / s.support;
    s.f05 = F05(s.precision, s.recall);
  }
  FinishMean(&scores);
  return scores;
}

StageScores ClassPriorScores(const ConfusionMatrix& confusion) {
  StageScores scores;
  const int k = confusion.num_classes();
  scores.classes.resize(static_cast<size_t>(k));
  const uint64_t total = confusion.Total();
  for (int c = 0; c < k; ++c) {
    ClassScores& s = scores.classes[static_cast<size_t>(c)];
    s.support = confusion.Support(c);
    const double prior = total > 0 ? static_cast<double>(s.support) / total : 0.0;
    s.precision = prior;
    s.recall = prior;
    s.f05 = F05(prior, prior);  // = prior
  }
  FinishMean(&scores);
  return scores;
}

}  // namespace ul::eval
