#pragma once
// Eigen cuts a large matrix product into blocks sized from the CPU's caches, and the blocks set
// the order in which its sums are rounded. Pinned to one size (Eigen's own x86-64 defaults) before
// main, a product gives the same bits on every x86-64 machine running the same build, whatever
// its caches (the build itself has -ffp-contract=off: no fused multiply-adds chosen by the
// compiler either). What stays the machine's: the C library's exp, log, sin and cos, which glibc
// may take in a variant for the CPU (with FMA).
#include <Eigen/Core>

namespace handlab::analysis {

inline const bool kEigenBlockingPinned = [] {
  Eigen::setCpuCacheSizes(32 * 1024, 256 * 1024, 2 * 1024 * 1024);
  return true;
}();

}  // namespace handlab::analysis
