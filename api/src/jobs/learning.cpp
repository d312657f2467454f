// What the learned jobs share: their samples as exponential maps, and the train/test split.
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>

#include <cmath>
#include <limits>
#include <map>
#include <numeric>

#include "common.h"

namespace handlab::api {

LearningSet learning_set(const JobInput& input, const std::vector<analysis::Quats>& joints,
                         const std::string& split, double test_fraction, std::uint64_t seed) {
  using analysis::kJoints;
  LearningSet s;
  Eigen::Index frames = 0;
  for (const auto& q : joints) frames += q.rows() / kJoints;
  s.x.resize(frames, 3 * kJoints);
  std::map<std::string, int> movement_index;
  Eigen::Index at = 0;
  analysis::Vec3s v;
  for (std::size_t t = 0; t < joints.size(); ++t) {
    analysis::log(joints[t], v);  // one row per frame and joint, frame-major
    const Eigen::Index n = joints[t].rows() / kJoints;
    s.x.middleRows(at, n) = Eigen::Map<const analysis::RowMatrix>(v.data(), n, 3 * kJoints);
    const std::string& m = input.trials[t].samples.id.movement;
    const auto [it, added] = movement_index.emplace(m, static_cast<int>(s.movements.size()));
    if (added) s.movements.push_back(m);
    s.trial.insert(s.trial.end(), static_cast<std::size_t>(n), t);
    s.movement.insert(s.movement.end(), static_cast<std::size_t>(n), it->second);
    at += n;
  }
  s.test.assign(static_cast<std::size_t>(frames), false);
  if (split == "trial") {
    // Per participant and movement: the trial with the highest number, when there are two.
    std::map<std::pair<std::string, std::string>, std::vector<std::size_t>> trials;
    for (std::size_t t = 0; t < input.trials.size(); ++t)
      trials[{input.trials[t].samples.id.participant, input.trials[t].samples.id.movement}]
          .push_back(t);
    std::vector<bool> held(input.trials.size(), false);
    int held_trials = 0;
    for (const auto& [key, list] : trials) {
      if (list.size() < 2) continue;
      const auto last = *std::max_element(list.begin(), list.end(), [&](auto a, auto b) {
        return input.trials[a].samples.id.trial < input.trials[b].samples.id.trial;
      });
      held[last] = true;
      ++held_trials;
    }
    for (std::size_t i = 0; i < s.test.size(); ++i) s.test[i] = held[s.trial[i]];
    s.split = {{"kind", "trial"},
               {"about", "the last trial of each participant's movement held out"},
               {"test_trials", held_trials}};
  } else {
    std::vector<std::size_t> order(static_cast<std::size_t>(frames));
    std::iota(order.begin(), order.end(), 0);
    analysis::Random rng(seed);
    for (std::size_t i = order.size(); i > 1; --i)
      std::swap(order[i - 1], order[rng.below(static_cast<std::uint32_t>(i))]);
    const auto n_test =
        static_cast<std::size_t>(std::ceil(test_fraction * static_cast<double>(frames)));
    for (std::size_t i = 0; i < n_test; ++i) s.test[order[i]] = true;
    s.split = {{"kind", "random"},
               {"about", "a seeded frame-level share held out"},
               {"test_fraction", test_fraction},
               {"seed", seed}};
  }
  const std::size_t n_test = s.test_rows();
  s.split["train_rows"] = static_cast<std::size_t>(frames) - n_test;
  s.split["test_rows"] = n_test;
  if (n_test == 0 || n_test == static_cast<std::size_t>(frames))
    throw InputError(input.source, 0, "",
                     "the " + split + " split leaves no frames to " +
                         (n_test == 0 ? "test on" : "train on") +
                         (split == "trial" ? " (it needs 2 or more trials of a movement)" : ""));
  return s;
}

std::vector<int> cv_folds(const LearningSet& set, const std::string& split, int k,
                          std::uint64_t seed, const std::string& source) {
  const bool by_trial = split == "trial";
  // The units dealt to the folds, per movement: trials, or frames.
  std::vector<std::vector<std::size_t>> units(set.movements.size());
  std::size_t last_trial = std::numeric_limits<std::size_t>::max();
  for (std::size_t i = 0; i < set.trial.size(); ++i) {
    auto& mine = units[static_cast<std::size_t>(set.movement[i])];
    if (!by_trial)
      mine.push_back(i);
    else if (set.trial[i] != last_trial)  // a trial's frames are consecutive
      mine.push_back(set.trial[i]);
    last_trial = set.trial[i];
  }
  analysis::Random rng(analysis::stream_seed(seed, 0xCF));
  std::vector<int> fold_of_unit(by_trial ? set.trial.back() + 1 : set.trial.size(), 0);
  std::size_t dealt = 0;
  for (auto& list : units) {
    for (std::size_t i = list.size(); i > 1; --i)
      std::swap(list[i - 1], list[rng.below(static_cast<std::uint32_t>(i))]);
    for (const std::size_t u : list)
      fold_of_unit[u] = static_cast<int>(dealt++ % static_cast<std::size_t>(k));
  }
  if (dealt < static_cast<std::size_t>(k))
    throw InputError(source, 0, "/params/cv",
                     std::to_string(k) + " folds need " + std::to_string(k) + " or more " +
                         (by_trial ? "recorded trials" : "frames") + "; the input has " +
                         std::to_string(dealt));
  std::vector<int> fold(set.trial.size());
  for (std::size_t i = 0; i < fold.size(); ++i) fold[i] = fold_of_unit[by_trial ? set.trial[i] : i];
  return fold;
}

nlohmann::json cv_summary(int k, const std::string& name, const std::vector<double>& per_fold) {
  double mean = 0.0, sq = 0.0;
  for (const double v : per_fold) mean += v;
  mean /= static_cast<double>(per_fold.size());
  for (const double v : per_fold) sq += (v - mean) * (v - mean);
  return {{"folds", k},
          {"fold_" + name, per_fold},
          {name + "_mean", mean},
          {name + "_sd", std::sqrt(sq / static_cast<double>(per_fold.size()))}};
}

}  // namespace handlab::api
