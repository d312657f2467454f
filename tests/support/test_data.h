#pragma once
// Test fixtures: files under tests/data/ (see its README for where each came from), read at test
// time so no reference number is ever pasted into a test.
#include <handlab/analysis/quaternion.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

namespace handlab::test {

std::filesystem::path data_path(const std::string& relative);
nlohmann::json load_json(const std::string& relative);

// JSON [w, x, y, z] → Quat; [[...], ...] → Quats; [a, b, c] → Vec3.
analysis::Quat quat(const nlohmann::json& j);
analysis::Quats quats(const nlohmann::json& j);
analysis::Vec3 vec3(const nlohmann::json& j);
Eigen::VectorXd vector(const nlohmann::json& j);

// A fresh, empty directory for one test, removed with the object.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

std::string read_file(const std::filesystem::path& p);
void write_file(const std::filesystem::path& p, const std::string& content);

}  // namespace handlab::test
