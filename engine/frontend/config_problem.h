// engine/frontend/config_problem.h
// A stage setting outside its range: the field and what it must be. Each stage's options
// struct has one Validate...Config function returning this (front end: superpixels.h, planes.h,
// patches.h; learn, which depends on the front end: vocabulary.h, quantiser.h, chow_liu.h,
// classifier.h, exemplars.h for the sensor and exemplars sections); the stage and the learn
// config parser (engine/learn/config.cc) both call it, so the ranges they enforce are one and
// the same.
#pragma once

#include <optional>
#include <string>
#include <utility>

#include "engine/status.h"

namespace ul::frontend {

struct ConfigProblem {
  std::string field;     ///< the options struct's field, spelt as its config key ("min_size")
  std::string value;     ///< the value found, as text ("-1")
  std::string expected;  ///< what the field must be, completing "must be ..." ("in [0, 23]")
};

/// Collects the first failed check of an options struct, in the order checked:
///   FirstConfigProblem p;
///   p.Check(c.min_size >= 0, "min_size", c.min_size, ">= 0");
///   return p.problem();
class FirstConfigProblem {
 public:
  template <typename T>
  void Check(bool ok, const char* field, T value, std::string expected) {
    if (!ok && !problem_) problem_ = ConfigProblem{field, std::to_string(value), std::move(expected)};
  }
  const std::optional<ConfigProblem>& problem() const { return problem_; }

 private:
  std::optional<ConfigProblem> problem_;
};

/// Ok for no problem; else kInvalidArgument "<where>: <field> = <value>; expected <expected>".
Status ConfigProblemStatus(const char* where, const std::optional<ConfigProblem>& problem);

}  // namespace ul::frontend
