// The full `pca` job (joint quaternions, 5 Hz filter, Markley means, exponential maps, PCA,
// reconstruction RMSE for k = 1..6) on one paper-size participant and on everyone pooled, for
// bench/run to set beside scikit-learn doing the same on the same data.
//   pca_bench DIR     reads DIR/recording.long.csv (untimed), prints JSON: seconds (best of 3)
//                     and the explained-variance ratios and RMSE of each run
#include <handlab/api/io/recording_csv.h>
#include <handlab/api/jobs.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <tuple>

int main(int argc, char** argv) {
  using namespace handlab;
  if (argc != 2) {
    std::cerr << "usage: pca_bench DIR\n";
    return 2;
  }
  const std::string path = std::string(argv[1]) + "/recording.long.csv";
  std::ifstream in(path, std::ios::binary);
  const auto recording = api::io::read_recording_csv(in, path);
  const api::JobInput everyone =
      api::job_input(recording, analysis::identity_boresight(), 100.0, path);
  api::JobInput first = everyone;
  std::erase_if(first.trials, [&](const api::JobTrial& t) {
    return t.samples.id.participant != everyone.trials.front().samples.id.participant;
  });
  nlohmann::json out;
  const std::tuple<const char*, const api::JobInput*, const char*> runs[] = {
      {"participant", &first, "participant"}, {"pooled", &everyone, "pooled"}};
  for (const auto& [name, input, by] : runs) {
    const nlohmann::json params{{"by", by}, {"groups", {"combined"}}, {"eigenpostures", 0}};
    double best = 1e300;
    nlohmann::json result;
    for (int i = 0; i < 3; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      result = api::run_job("pca", params, *input).result;
      best = std::min(best,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    const auto& r = result.at("results").at(0);
    out[name] = {{"seconds", best},
                 {"n_samples", r.at("n_samples")},
                 {"explained_variance_ratio", r.at("explained_variance_ratio")},
                 {"reconstruction_rmse_deg", r.at("reconstruction_rmse_deg")}};
  }
  std::cout << out.dump() << '\n';
}
