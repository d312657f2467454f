#include "test_data.h"

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace handlab::test {

std::filesystem::path data_path(const std::string& relative) {
  return std::filesystem::path(HANDLAB_TEST_DATA_DIR) / relative;
}

nlohmann::json load_json(const std::string& relative) {
  std::ifstream in(data_path(relative));
  if (!in) throw std::runtime_error("cannot open test data " + data_path(relative).string());
  return nlohmann::json::parse(in);
}

analysis::Quat quat(const nlohmann::json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>(),
          j.at(3).get<double>()};
}

analysis::Quats quats(const nlohmann::json& j) {
  analysis::Quats q(static_cast<Eigen::Index>(j.size()), 4);
  for (std::size_t i = 0; i < j.size(); ++i)
    q.row(static_cast<Eigen::Index>(i)) = quat(j[i]).transpose();
  return q;
}

analysis::Vec3 vec3(const nlohmann::json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

Eigen::VectorXd vector(const nlohmann::json& j) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v[static_cast<Eigen::Index>(i)] = j[i].get<double>();
  return v;
}

TempDir::TempDir() {
  // Unique by process and by a counter; a left-over directory of the same name is skipped.
  static std::atomic<unsigned> made{0};
  const auto base = std::filesystem::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    auto p = base / ("handlab-test-" + std::to_string(::getpid()) + "-" + std::to_string(made++));
    if (std::filesystem::create_directory(p)) {
      path_ = p;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary directory");
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + p.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const std::filesystem::path& p, const std::string& content) {
  std::ofstream out(p, std::ios::binary);
  out << content;
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

}  // namespace handlab::test
