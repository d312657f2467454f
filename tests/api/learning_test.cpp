// Cross-validation folds of the learned jobs (issue 17 item 3): stratified by movement for
// frame-level splits, whole recorded trials for trial splits.
#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>

#include <map>
#include <set>

namespace handlab::api {
namespace {

// 2 movements × `trials` trials of `frames` frames each: the set's trial and movement columns.
LearningSet study(int trials, int frames) {
  LearningSet s;
  s.movements = {"P1", "P2"};
  for (int m = 0; m < 2; ++m)
    for (int t = 0; t < trials; ++t)
      for (int f = 0; f < frames; ++f) {
        s.trial.push_back(static_cast<std::size_t>(m * trials + t));
        s.movement.push_back(m);
      }
  return s;
}

TEST(CrossValidation, TrialFoldsKeepEachRecordedTrialWholeAndHoldEveryMovement) {
  const LearningSet s = study(5, 7);
  const std::vector<int> fold = cv_folds(s, "trial", 5, 3, "test");
  ASSERT_EQ(fold.size(), s.trial.size());
  std::map<std::size_t, std::set<int>> folds_of_trial;
  std::map<int, std::set<int>> movements_of_fold;
  for (std::size_t i = 0; i < fold.size(); ++i) {
    folds_of_trial[s.trial[i]].insert(fold[i]);
    movements_of_fold[fold[i]].insert(s.movement[i]);
  }
  for (const auto& [trial, folds] : folds_of_trial) EXPECT_EQ(folds.size(), 1u) << trial;
  ASSERT_EQ(movements_of_fold.size(), 5u);
  for (const auto& [f, movements] : movements_of_fold) EXPECT_EQ(movements.size(), 2u) << f;
  EXPECT_EQ(cv_folds(s, "trial", 5, 3, "test"), fold);  // seeded
  EXPECT_NE(cv_folds(s, "trial", 5, 4, "test"), fold);
}

TEST(CrossValidation, FrameFoldsAreStratifiedByMovement) {
  const LearningSet s = study(3, 10);  // 30 frames of each movement
  const std::vector<int> fold = cv_folds(s, "random", 10, 0, "test");
  std::map<std::pair<int, int>, int> count;  // (fold, movement) → frames
  for (std::size_t i = 0; i < fold.size(); ++i) ++count[{fold[i], s.movement[i]}];
  ASSERT_EQ(count.size(), 20u);
  for (const auto& [key, n] : count) EXPECT_EQ(n, 3) << key.first << " " << key.second;
}

TEST(CrossValidation, MoreFoldsThanTrialsIsBadInputAndTheSummaryIsNumpys) {
  try {
    cv_folds(study(2, 5), "trial", 10, 0, "study.csv");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "/params/cv");
    EXPECT_NE(
        std::string(e.what()).find("10 folds need 10 or more recorded trials; the input has 4"),
        std::string::npos)
        << e.what();
  }
  // numpy: np.mean([0.5, 0.75, 1.0]) = 0.75, np.std(...) = 0.2041241452319315
  const auto j = cv_summary(3, "accuracy", {0.5, 0.75, 1.0});
  EXPECT_EQ(j.at("folds"), 3);
  EXPECT_DOUBLE_EQ(j.at("accuracy_mean").get<double>(), 0.75);
  EXPECT_NEAR(j.at("accuracy_sd").get<double>(), 0.2041241452319315, 1e-15);
  EXPECT_EQ(j.at("fold_accuracy").size(), 3u);
}

}  // namespace
}  // namespace handlab::api
