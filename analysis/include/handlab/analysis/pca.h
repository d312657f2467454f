#pragma once
// PCA on exponential maps (SPEC §5, paper Algorithm 3): features, the decomposition itself,
// reconstruction with k components and its angle RMSE (eq. 6), and eigenpostures (eq. 9–10).
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/quaternion.h>

#include <Eigen/Dense>
#include <array>
#include <vector>

namespace handlab::analysis {

// scikit-learn's PCA().fit(X): columns centred by their mean; explained variance = eigenvalues
// of the covariance (n − 1 denominator), descending; each component's largest-|·| entry > 0.
struct Pca {
  Eigen::VectorXd mean;                      // per column
  Eigen::VectorXd explained_variance;        // per component
  Eigen::VectorXd explained_variance_ratio;  // sums to 1 (all zero for a constant X)
  RowMatrix components;                      // row i = PC i
  Eigen::Index n_samples = 0;
};
// Throws std::invalid_argument for fewer than 2 rows.
Pca fit_pca(const RowMatrix& x);

// SPEC §5 features of joint quaternions (n_frames × 15 rows, frame-major): per joint the Markley
// mean μⱼ of its column, the column hemispherised against it, xᵢⱼ = log(conj(μⱼ) ⊗ qᵢⱼ).
// x is n_frames × 45, joint-major (joint 1 x, y, z, joint 2 …). Throws std::invalid_argument when
// a joint has no unique mean.
struct ExpmapFeatures {
  std::array<Quat, kJoints> mu;
  RowMatrix x;
  long hemisphere_flips = 0;
};
ExpmapFeatures expmap_features(const Quats& joints);

// Joint quaternions from features: q̂ᵢⱼ = μⱼ ⊗ exp(xᵢⱼ) (n_frames × 15 rows).
Quats joints_from_features(const std::array<Quat, kJoints>& mu, const RowMatrix& x);

// r = mean + (X − mean)·E_k·E_kᵀ with the first k components.
RowMatrix reconstruct(const Pca& p, const RowMatrix& x, Eigen::Index k);

// Eq. 6 over every frame and joint, degrees; per_joint (15) when given.
double angle_rmse_deg(const Quats& q, const Quats& q_hat,
                      std::array<double, kJoints>* per_joint = nullptr);

// Eq. 6 of the reconstruction with k = 1..max_k components, degrees, without materialising
// the reconstructed quaternions: the scores once, then one rank-one update per k. `q` are the
// quaternions the features were made from (f = expmap_features(q)).
std::vector<double> reconstruction_rmse_deg(const Quats& q, const ExpmapFeatures& f, const Pca& p,
                                            Eigen::Index max_k);

// Eigenposture of PC i (eq. 9–10): μⱼ ⊗ exp(c·σᵢ·eᵢⱼ) per joint, c = ±2 by default; σᵢ is the
// square root of the PC's explained variance.
std::array<Quat, kJoints> eigenposture(const ExpmapFeatures& f, const Pca& p, Eigen::Index i,
                                       double c);

}  // namespace handlab::analysis
