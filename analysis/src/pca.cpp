#include <handlab/analysis/average.h>
#include <handlab/analysis/numerics.h>
#include <handlab/analysis/pca.h>
#include <handlab/analysis/rotation.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace handlab::analysis {

Pca fit_pca(const RowMatrix& x) {
  if (x.rows() < 2) throw std::invalid_argument("PCA needs at least 2 samples");
  Pca p;
  p.n_samples = x.rows();
  p.mean = x.colwise().mean().transpose();
  const RowMatrix centred = x.rowwise() - p.mean.transpose();
  // The covariance by a rank update of its lower triangle: one pass over the data.
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(x.cols(), x.cols());
  cov.selfadjointView<Eigen::Lower>().rankUpdate(centred.transpose(),
                                                 1.0 / static_cast<double>(x.rows() - 1));
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  if (eig.info() != Eigen::Success) throw std::runtime_error("PCA: the eigensolver failed");
  const Eigen::Index d = x.cols();
  p.explained_variance.resize(d);
  p.components.resize(d, d);
  for (Eigen::Index i = 0; i < d; ++i) {  // descending
    const Eigen::Index from = d - 1 - i;
    p.explained_variance[i] = std::max(0.0, eig.eigenvalues()[from]);
    Eigen::VectorXd v = eig.eigenvectors().col(from);
    Eigen::Index largest = 0;
    v.cwiseAbs().maxCoeff(&largest);
    if (v[largest] < 0) v = -v;
    p.components.row(i) = v.transpose();
  }
  const double total = p.explained_variance.sum();
  p.explained_variance_ratio =
      total > 0 ? Eigen::VectorXd(p.explained_variance / total) : Eigen::VectorXd::Zero(d);
  return p;
}

ExpmapFeatures expmap_features(const Quats& joints) {
  const Eigen::Index n = joints.rows() / kJoints;
  ExpmapFeatures f;
  f.x.resize(n, 3 * kJoints);
  Quats column(n, 4);
  for (int j = 0; j < kJoints; ++j) {
    for (Eigen::Index i = 0; i < n; ++i) column.row(i) = joints.row(i * kJoints + j);
    const auto mu = markley_mean(column);
    if (!mu)
      throw std::invalid_argument(std::string("joint ") +
                                  std::string(kJointTable[static_cast<std::size_t>(j)].name) +
                                  " has no unique mean orientation");
    f.mu[static_cast<std::size_t>(j)] = *mu;
    f.hemisphere_flips += hemispherize(column, *mu);
    const Quat inv = conj(*mu);
    for (Eigen::Index i = 0; i < n; ++i)
      f.x.block<1, 3>(i, 3 * j) = log(mul(inv, column.row(i).transpose())).transpose();
  }
  return f;
}

Quats joints_from_features(const std::array<Quat, kJoints>& mu, const RowMatrix& x) {
  Quats q(x.rows() * kJoints, 4);
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    for (int j = 0; j < kJoints; ++j)
      q.row(i * kJoints + j) =
          mul(mu[static_cast<std::size_t>(j)], exp(Vec3(x.block<1, 3>(i, 3 * j).transpose())))
              .transpose();
  return q;
}

RowMatrix reconstruct(const Pca& p, const RowMatrix& x, Eigen::Index k) {
  const auto e = p.components.topRows(k);  // k × d
  const RowMatrix scores = (x.rowwise() - p.mean.transpose()) * e.transpose();
  return (scores * e).rowwise() + p.mean.transpose();
}

double angle_rmse_deg(const Quats& q, const Quats& q_hat, std::array<double, kJoints>* per_joint) {
  std::array<double, kJoints> sum{};
  for (Eigen::Index r = 0; r < q.rows(); ++r) {
    const double a = angle_between(q.row(r).transpose(), q_hat.row(r).transpose());
    sum[static_cast<std::size_t>(r % kJoints)] += a * a;
  }
  const double frames = static_cast<double>(q.rows() / kJoints);
  constexpr double kDeg = 180.0 / std::numbers::pi;
  double total = 0;
  for (std::size_t j = 0; j < sum.size(); ++j) {
    total += sum[j];
    if (per_joint) (*per_joint)[j] = std::sqrt(sum[j] / frames) * kDeg;
  }
  return std::sqrt(total / (frames * kJoints)) * kDeg;
}

std::vector<double> reconstruction_rmse_deg(const Quats& q, const ExpmapFeatures& f, const Pca& p,
                                            Eigen::Index max_k) {
  const Eigen::Index n = f.x.rows();
  max_k = std::min(max_k, p.components.rows());
  // a = conj(qᵢⱼ) ⊗ μⱼ, so that θ(q, μ ⊗ exp(r)) = |log(a ⊗ exp(r))|.
  Quats a(n * kJoints, 4);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int j = 0; j < kJoints; ++j)
      a.row(i * kJoints + j) =
          mul(conj(q.row(i * kJoints + j).transpose()), f.mu[static_cast<std::size_t>(j)])
              .transpose();
  const RowMatrix scores =
      (f.x.rowwise() - p.mean.transpose()) * p.components.topRows(max_k).transpose();
  RowMatrix r = p.mean.transpose().replicate(n, 1);
  std::vector<double> out;
  for (Eigen::Index k = 0; k < max_k; ++k) {
    r.noalias() += scores.col(k) * p.components.row(k);
    double sum = 0;
    for (Eigen::Index i = 0; i < n; ++i)
      for (int j = 0; j < kJoints; ++j) {
        const Quat e = exp(Vec3(r(i, 3 * j), r(i, 3 * j + 1), r(i, 3 * j + 2)));
        const Quat c = mul(a.row(i * kJoints + j).transpose(), e);
        const double angle = 2.0 * std::atan2(c.tail<3>().norm(), std::abs(c[0]));
        sum += angle * angle;
      }
    out.push_back(std::sqrt(sum / static_cast<double>(n * kJoints)) * 180.0 / std::numbers::pi);
  }
  return out;
}

std::array<Quat, kJoints> eigenposture(const ExpmapFeatures& f, const Pca& p, Eigen::Index i,
                                       double c) {
  const double sigma = std::sqrt(p.explained_variance[i]);
  std::array<Quat, kJoints> out;
  for (int j = 0; j < kJoints; ++j)
    out[static_cast<std::size_t>(j)] =
        mul(f.mu[static_cast<std::size_t>(j)],
            exp(Vec3(c * sigma * p.components.block<1, 3>(i, 3 * j).transpose())));
  return out;
}

}  // namespace handlab::analysis
