#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/analysis/simulator.h>

#include <cmath>
#include <numbers>

namespace handlab::analysis {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

// A random rotation of angle ~ N(0, σ) about a uniformly random axis.
Quat small_rotation(Random& rng, double sigma_deg) {
  const double x = rng.normal(), y = rng.normal(), z = rng.normal();  // in this order
  Vec3 axis(x, y, z);
  axis.normalize();
  return exp(axis * (rng.normal() * sigma_deg * kRad));
}

}  // namespace

std::uint64_t mix_seed(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

std::array<Quat, kJoints> joint_rotations(const Posture& p) {
  std::array<Vec3, kJoints> euler;  // (roll, yaw, pitch) degrees per joint
  euler.fill(Vec3::Zero());         // Eigen does not zero-initialise
  for (int d = 0; d < kDisplayDofs; ++d) {
    const DisplayDof& dof = kDisplayDofTable[static_cast<std::size_t>(d)];
    euler[static_cast<std::size_t>(dof.joint)][static_cast<int>(dof.axis)] =
        p[static_cast<std::size_t>(d)];
  }
  std::array<Quat, kJoints> r;
  for (std::size_t j = 0; j < r.size(); ++j)
    r[j] = from_euler_xzy(euler[j][0] * kRad, euler[j][1] * kRad, euler[j][2] * kRad);
  return r;
}

std::array<Quat, kStations> segment_orientations(const Posture& p, const Quat& placement) {
  const auto r = joint_rotations(p);
  std::array<Quat, kStations> seg;
  seg[0] = placement;
  // kJointTable lists every parent before its children.
  for (std::size_t j = 0; j < kJointTable.size(); ++j) {
    const Joint& joint = kJointTable[j];
    seg[static_cast<std::size_t>(joint.child - 1)] =
        mul(seg[static_cast<std::size_t>(joint.parent - 1)], r[j]);
  }
  return seg;
}

double minimum_jerk(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
}

SimulatedParticipant simulated_participant(std::uint64_t seed, const SimulatorSettings& s) {
  Random rng(mix_seed(seed));
  SimulatedParticipant p;
  p.placement = small_rotation(rng, s.placement_deg);
  for (auto& m : p.mount) m = small_rotation(rng, s.mount_deg);
  p.target_scale = 1.0 + s.variation * rng.normal();
  for (auto& o : p.offset) o = s.variation * 10.0 * rng.normal();  // σ = variation × 10°
  p.tremor_hz = 8.0 + 4.0 * rng.uniform();
  for (auto& ph : p.tremor_phase) ph = rng.uniform(0.0, 2.0 * std::numbers::pi);
  return p;
}

Posture posture_at(const Posture& target, const SimulatedParticipant& who,
                   const SimulatorSettings& s, double t) {
  const double k = minimum_jerk(s.move_s > 0.0 ? t / s.move_s : 1.0);
  Posture p;
  for (std::size_t d = 0; d < p.size(); ++d)
    p[d] = k * (who.target_scale * target[d] + who.offset[d]);
  return p;
}

std::array<Quat, kStations> sensor_frame(const Posture& target, const SimulatedParticipant& who,
                                         const SimulatorSettings& s, double t, std::uint64_t seed,
                                         std::uint64_t frame) {
  Posture p = posture_at(target, who, s, t);
  for (std::size_t d = 0; d < p.size(); ++d)
    p[d] +=
        who.tremor_deg * std::sin(2.0 * std::numbers::pi * who.tremor_hz * t + who.tremor_phase[d]);
  const auto seg = segment_orientations(p, who.placement);
  Random rng(mix_seed(seed ^ mix_seed(frame)));
  std::array<Quat, kStations> q;
  for (std::size_t st = 0; st < q.size(); ++st) {
    q[st] = mul(mul(seg[st], who.mount[st]), small_rotation(rng, s.noise_deg));
    if (rng.uniform() < s.flip_probability) q[st] = -q[st];
  }
  return q;
}

Posture default_target(std::uint64_t seed) {
  Random rng(mix_seed(seed));
  Posture p;
  for (std::size_t d = 0; d < p.size(); ++d) {
    switch (kDisplayDofTable[d].axis) {
      case EulerAxis::pitch:
        p[d] = rng.uniform(0.0, 90.0);
        break;
      case EulerAxis::yaw:
        p[d] = rng.uniform(-15.0, 15.0);
        break;
      case EulerAxis::roll:
        p[d] = rng.uniform(-20.0, 20.0);
        break;
    }
  }
  return p;
}

Posture simulated_posture(std::string_view movement_id) {
  std::uint64_t h = 0xcbf29ce484222325ULL;  // FNV-1a, 64 bits
  for (const char c : movement_id) h = (h ^ static_cast<unsigned char>(c)) * 0x100000001b3ULL;
  return default_target(h);
}

}  // namespace handlab::analysis
