#pragma once
// Markley quaternion average and hemispherisation (SPEC §2; paper Algorithms 1 and 2).
#include <handlab/analysis/quaternion.h>

#include <optional>
#include <span>

namespace handlab::analysis {

// Markley average: the eigenvector of M = Σ wᵢ qᵢqᵢᵀ (4×4) with the largest eigenvalue, sign
// fixed so that w > 0 (w = 0: the first non-zero component > 0); q and −q contribute alike.
// Returns nullopt when there is no unique mean: no samples, all weights zero, or the two largest
// eigenvalues tie (relative gap below kMarkleyTieTolerance). Weights must be ≥ 0.
inline constexpr double kMarkleyTieTolerance = 1e-10;

std::optional<Quat> markley_mean(const Quats& q);
std::optional<Quat> markley_mean(const Quats& q, std::span<const double> weights);

// The largest angle θ(mean, qᵢ) (rad, SPEC §2) of any row from `mean`: how still a window was.
double max_deviation(const Quats& q, const Quat& mean);

// Algorithm 1: negates every row with q·ref < 0 (dot = 0 keeps q). Returns how many were flipped.
long hemispherize(Quats& q, const Quat& ref);

}  // namespace handlab::analysis
