#include <handlab/analysis/average.h>
#include <handlab/analysis/rotation.h>

#include <Eigen/Eigenvalues>
#include <stdexcept>

namespace handlab::analysis {
namespace {

// Eigenvectors have no sign; the mean's is w > 0, or the first non-zero component > 0 when
// w = 0 (Algorithm 2 as SPEC §2 fixes it). "Zero" allows for the solver's rounding.
Quat fix_sign(const Quat& q) {
  constexpr double kZero = 1e-12;
  for (int i = 0; i < 4; ++i) {
    if (q[i] > kZero) return q;
    if (q[i] < -kZero) return -q;
  }
  return q;
}

std::optional<Quat> top_eigenvector(const Eigen::Matrix4d& m) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(m);
  if (solver.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector4d& ev = solver.eigenvalues();  // ascending
  if (!(ev[3] > 0.0) || ev[3] - ev[2] <= kMarkleyTieTolerance * ev[3]) return std::nullopt;
  return fix_sign(solver.eigenvectors().col(3).normalized());
}

}  // namespace

// Paper Algorithm 2 (Markley et al. 2007): M = QᵀQ.
std::optional<Quat> markley_mean(const Quats& q) {
  if (q.rows() == 0) return std::nullopt;
  return top_eigenvector(q.transpose() * q);
}

std::optional<Quat> markley_mean(const Quats& q, std::span<const double> weights) {
  if (static_cast<Eigen::Index>(weights.size()) != q.rows())
    throw std::invalid_argument("markley_mean: one weight per quaternion is needed");
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    const double w = weights[static_cast<std::size_t>(i)];
    if (!(w >= 0.0)) throw std::invalid_argument("markley_mean: weights must be >= 0");
    const Quat qi = q.row(i).transpose();
    m.noalias() += w * qi * qi.transpose();
  }
  return top_eigenvector(m);
}

double max_deviation(const Quats& q, const Quat& mean) {
  double worst = 0.0;
  for (Eigen::Index i = 0; i < q.rows(); ++i)
    worst = std::max(worst, angle_between(mean, q.row(i).transpose().normalized()));
  return worst;
}

// Paper Algorithm 1.
long hemispherize(Quats& q, const Quat& ref) {
  long flips = 0;
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    if (q.row(i).dot(ref.transpose()) < 0.0) {
      q.row(i) = -q.row(i);
      ++flips;
    }
  }
  return flips;
}

}  // namespace handlab::analysis
