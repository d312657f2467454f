#pragma once
// Butterworth low-pass design and zero-phase filtering (SPEC §4), equal to scipy.signal's
// butter(order, cutoff, fs=fs), lfilter_zi(b, a) and filtfilt(b, a, x) with its defaults.
#include <handlab/analysis/quaternion.h>

#include <Eigen/Core>

namespace handlab::analysis {

// A digital IIR filter in transfer-function form, a[0] = 1.
struct Iir {
  Eigen::VectorXd b;
  Eigen::VectorXd a;
  // scipy filtfilt's default pad length: 3·max(len(a), len(b)) (9 for order 2).
  Eigen::Index padlen() const { return 3 * std::max(a.size(), b.size()); }
};

// Digital Butterworth low-pass: analogue prototype, pre-warped bilinear transform (scipy butter).
// Throws std::invalid_argument unless order ≥ 1 and 0 < cutoff_hz < fs_hz / 2.
Iir butterworth_lowpass(int order, double cutoff_hz, double fs_hz);

// Steady-state of the direct-form-II-transposed states for a unit step (scipy lfilter_zi).
Eigen::VectorXd lfilter_zi(const Iir& f);

// Zero-phase forward–backward filtering of every column of x, in place, exactly as scipy
// filtfilt(b, a, x, axis=0): odd extension of padlen samples at both ends, lfilter_zi initial
// states scaled by the first sample of each pass. Columns are filtered independently (the row-major
// layout lets one pass run all columns as SIMD lanes). Throws std::invalid_argument when
// x.rows() ≤ padlen: a too-short signal is an error, never passed through.
void filtfilt(const Iir& f, Eigen::Ref<RowMatrix> x);
void filtfilt(const Iir& f, Eigen::VectorXd& x);

// The delay, in samples, that f gives a slow signal: its group delay at 0 Hz,
// Σk·b[k]/Σb[k] − Σk·a[k]/Σa[k] (scipy.signal.group_delay at w = 0).
double dc_group_delay_samples(const Iir& f);

// f run forward only, sample by sample, on `columns` signals at once, `passes` times in cascade:
// the causal stand-in for filtfilt when samples arrive one at a time. Two passes have filtfilt's
// magnitude response |H|² and, instead of its zero phase, a delay of twice f's.
class CausalFilter {
 public:
  CausalFilter(Iir f, Eigen::Index columns, int passes);
  // Filters one sample of every column in place. The first sample after construction or
  // reset() starts every pass in the steady state of that sample (lfilter_zi scaled by it), so
  // a constant signal passes unchanged from the start.
  void step(Eigen::Ref<Eigen::RowVectorXd> x);
  void reset() { started_ = false; }
  double delay_samples() const { return passes_ * dc_group_delay_samples(f_); }

 private:
  Iir f_;
  int passes_;
  Eigen::VectorXd zi_;
  Eigen::MatrixXd state_;  // (passes · order) × columns, direct form II transposed
  bool started_ = false;
};

}  // namespace handlab::analysis
