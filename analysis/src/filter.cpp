#include <handlab/analysis/filter.h>

#include <Eigen/LU>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace handlab::analysis {
namespace {

using Complex = std::complex<double>;

// Coefficients of Π (s − rᵢ), highest power first (numpy.poly).
std::vector<Complex> poly(const std::vector<Complex>& roots) {
  std::vector<Complex> c{1.0};
  for (const Complex& r : roots) {
    c.push_back(0.0);
    for (std::size_t i = c.size() - 1; i > 0; --i) c[i] -= r * c[i - 1];
  }
  return c;
}

// The taps of f padded to a common length m = max(len(a), len(b)), as scipy's lfilter sees them.
struct Taps {
  std::vector<double> b, a;
  explicit Taps(const Iir& f) {
    const auto m = static_cast<std::size_t>(std::max(f.a.size(), f.b.size()));
    b.assign(m, 0.0);
    a.assign(m, 0.0);
    for (Eigen::Index i = 0; i < f.b.size(); ++i) b[static_cast<std::size_t>(i)] = f.b[i] / f.a[0];
    for (Eigen::Index i = 0; i < f.a.size(); ++i) a[static_cast<std::size_t>(i)] = f.a[i] / f.a[0];
  }
};

// One direct-form-II-transposed pass over `rows` rows of `cols` lanes, in place, in the given
// direction, starting from states z (m−1 rows of `cols`), as scipy lfilter's inner loop:
// y = z₀ + b₀x; zₖ = zₖ₊₁ + bₖ₊₁x − aₖ₊₁y; z_last = b_last·x − a_last·y.
void lfilter_pass(const Taps& t, double* data, Eigen::Index rows, Eigen::Index cols, bool backward,
                  std::vector<double>& z) {
  const std::size_t m = t.b.size();
  const auto c = static_cast<std::size_t>(cols);
  std::vector<double> y(c);
  for (Eigen::Index r = 0; r < rows; ++r) {
    double* x = data + (backward ? rows - 1 - r : r) * cols;
    for (std::size_t j = 0; j < c; ++j) y[j] = z[j] + t.b[0] * x[j];
    for (std::size_t k = 0; k + 2 < m; ++k) {
      double* zk = z.data() + k * c;
      const double* zn = zk + c;
      for (std::size_t j = 0; j < c; ++j) zk[j] = zn[j] + x[j] * t.b[k + 1] - y[j] * t.a[k + 1];
    }
    if (m >= 2) {
      double* zl = z.data() + (m - 2) * c;
      for (std::size_t j = 0; j < c; ++j) zl[j] = x[j] * t.b[m - 1] - y[j] * t.a[m - 1];
    }
    for (std::size_t j = 0; j < c; ++j) x[j] = y[j];
  }
}

}  // namespace

// scipy.signal.butter(order, cutoff, fs=fs): poles of the analogue prototype
// p = −exp(iπm/2N), m = −N+1, −N+3, …, N−1, scaled to the pre-warped cut-off
// 4·tan(π·Wn/2) (Wn = 2·cutoff/fs, bilinear at fs = 2), mapped by z = (4 + p)/(4 − p),
// N zeros at −1, gain k = warpedᴺ / Π(4 − p).
Iir butterworth_lowpass(int order, double cutoff_hz, double fs_hz) {
  if (order < 1 || order > 16)
    throw std::invalid_argument("butterworth: order must be 1..16, got " + std::to_string(order));
  if (!(fs_hz > 0.0) || !(cutoff_hz > 0.0) || !(cutoff_hz < fs_hz / 2.0))
    throw std::invalid_argument("butterworth: cut-off " + std::to_string(cutoff_hz) +
                                " Hz must lie strictly between 0 and the Nyquist frequency (" +
                                std::to_string(fs_hz / 2.0) + " Hz)");
  const double wn = 2.0 * cutoff_hz / fs_hz;
  const double fs2 = 4.0;
  const double warped = fs2 * std::tan(std::numbers::pi * wn / 2.0);

  std::vector<Complex> zpoles;
  Complex denominator = 1.0;
  for (int m = -order + 1; m < order; m += 2) {
    const Complex p = warped * -std::exp(Complex(0.0, std::numbers::pi * m / (2.0 * order)));
    zpoles.push_back((fs2 + p) / (fs2 - p));
    denominator *= fs2 - p;
  }
  const double gain = (std::pow(warped, order) / denominator).real();
  const std::vector<Complex> a = poly(zpoles);
  const std::vector<Complex> b = poly(std::vector<Complex>(static_cast<std::size_t>(order), -1.0));

  Iir f;
  f.b.resize(order + 1);
  f.a.resize(order + 1);
  for (int i = 0; i <= order; ++i) {
    f.b[i] = gain * b[static_cast<std::size_t>(i)].real();
    f.a[i] = a[static_cast<std::size_t>(i)].real();
  }
  return f;
}

// scipy.signal.lfilter_zi: solve (I − companion(a)ᵀ)·zi = b[1:] − a[1:]·b[0].
Eigen::VectorXd lfilter_zi(const Iir& f) {
  const Taps t(f);
  const auto n = static_cast<Eigen::Index>(t.b.size()) - 1;
  if (n == 0) return {};
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(n, n);
  Eigen::VectorXd rhs(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i + 1);
    m(i, 0) += t.a[k];
    if (i + 1 < n) m(i, i + 1) -= 1.0;
    rhs[i] = t.b[k] - t.a[k] * t.b[0];
  }
  return m.partialPivLu().solve(rhs);
}

// SPEC §4; equals scipy.signal.filtfilt(b, a, x, axis=0) with padtype 'odd', padlen 3·max(na, nb).
void filtfilt(const Iir& f, Eigen::Ref<RowMatrix> x) {
  const Eigen::Index n = x.rows(), cols = x.cols(), pad = f.padlen();
  if (n <= pad)
    throw std::invalid_argument("filtfilt: the signal has " + std::to_string(n) +
                                " samples; it must have more than padlen = " + std::to_string(pad));
  if (cols == 0) return;
  const Taps t(f);
  const Eigen::VectorXd zi = lfilter_zi(f);
  const auto states = static_cast<std::size_t>(zi.size());

  // Odd extension: [2x₀ − x[pad..1], x, 2x₋₁ − x[−2..−pad−1]].
  RowMatrix ext(n + 2 * pad, cols);
  for (Eigen::Index i = 0; i < pad; ++i) {
    ext.row(i) = 2.0 * x.row(0) - x.row(pad - i);
    ext.row(pad + n + i) = 2.0 * x.row(n - 1) - x.row(n - 2 - i);
  }
  ext.middleRows(pad, n) = x;

  std::vector<double> z(states * static_cast<std::size_t>(cols));
  const auto start = [&](Eigen::Index row) {
    for (std::size_t k = 0; k < states; ++k)
      for (Eigen::Index j = 0; j < cols; ++j)
        z[k * static_cast<std::size_t>(cols) + static_cast<std::size_t>(j)] =
            zi[static_cast<Eigen::Index>(k)] * ext(row, j);
  };
  start(0);
  lfilter_pass(t, ext.data(), ext.rows(), cols, false, z);
  start(ext.rows() - 1);
  lfilter_pass(t, ext.data(), ext.rows(), cols, true, z);
  x = ext.middleRows(pad, n);
}

void filtfilt(const Iir& f, Eigen::VectorXd& x) {
  Eigen::Map<RowMatrix> m(x.data(), x.size(), 1);
  filtfilt(f, m);
}

double dc_group_delay_samples(const Iir& f) {
  const auto centre = [](const Eigen::VectorXd& c) {
    return Eigen::VectorXd::LinSpaced(c.size(), 0.0, static_cast<double>(c.size() - 1)).dot(c) /
           c.sum();
  };
  return centre(f.b) - centre(f.a);
}

namespace {
int at_least_one(int passes) {
  if (passes < 1) throw std::invalid_argument("CausalFilter: passes must be at least 1");
  return passes;
}
}  // namespace

CausalFilter::CausalFilter(Iir f, Eigen::Index columns, int passes)
    : f_(std::move(f)),
      passes_(at_least_one(passes)),
      zi_(lfilter_zi(f_)),
      state_(static_cast<Eigen::Index>(passes_) * zi_.size(), columns) {}

void CausalFilter::step(Eigen::Ref<Eigen::RowVectorXd> x) {
  const Eigen::Index n = zi_.size();
  if (x.size() != state_.cols())
    throw std::invalid_argument("CausalFilter: a sample of " + std::to_string(x.size()) +
                                " values where " + std::to_string(state_.cols()) + " were set");
  for (int p = 0; p < passes_; ++p) {
    auto z = state_.middleRows(p * n, n);
    if (!started_) z = zi_ * x;  // the steady state of x (each pass's output is x again)
    const Eigen::RowVectorXd in = x;
    x = f_.b[0] * in + z.row(0);
    for (Eigen::Index k = 0; k + 1 < n; ++k)
      z.row(k) = f_.b[k + 1] * in + z.row(k + 1) - f_.a[k + 1] * x;
    z.row(n - 1) = f_.b[n] * in - f_.a[n] * x;
  }
  started_ = true;
}

}  // namespace handlab::analysis
