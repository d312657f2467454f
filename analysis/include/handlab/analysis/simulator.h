#pragma once
// The simulator's motion model (pure: time → joint angles → sensor quaternions; pacing and
// devices live in server/acquisition). A hand starts flat, moves with a minimum-jerk profile to
// the movement's target posture and holds it, with physiological tremor, sensor noise and
// q → −q sign flips as trackers report them. Seeded and deterministic.
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/quaternion.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace handlab::analysis {

// The 21 display DoF of SPEC §1 in degrees, in kDisplayDofTable order.
using Posture = std::array<double, kDisplayDofs>;

// Joint rotations of a posture: per joint, from_euler_xzy(rotation, abduction, flexion) with
// the joint's display DoFs (the others 0), in kJointTable order.
std::array<Quat, kJoints> joint_rotations(const Posture& p);

// Forward kinematics: the segment orientations (index = station − 1) in the source frame, with
// the REF segment at `placement` and each child = parent ⊗ its joint rotation. Then
// conj(seg_parent) ⊗ seg_child is the joint rotation again (eq. 3).
std::array<Quat, kStations> segment_orientations(const Posture& p, const Quat& placement);

// Minimum-jerk position along [0, 1] at normalised time s (clamped): 10s³ − 15s⁴ + 6s⁵.
double minimum_jerk(double s);

struct SimulatedParticipant {
  Quat placement = identity();  // fixed hand placement on the table
  // each sensor's fixed rotation on its segment (Eigen types are not zero-initialised)
  std::array<Quat, kStations> mount = [] {
    std::array<Quat, kStations> m;
    m.fill(identity());
    return m;
  }();
  double target_scale = 1.0;                  // how far this participant goes towards targets
  std::array<double, kDisplayDofs> offset{};  // per-DoF posture offset, degrees
  double tremor_hz = 9.0;
  double tremor_deg = 0.2;
  std::array<double, kDisplayDofs> tremor_phase{};
};

struct SimulatorSettings {
  double noise_deg = 0.15;        // sensor noise (rotation angle σ per sample)
  double flip_probability = 0.2;  // chance that a sample is reported as −q
  double move_s = 1.0;            // duration of the minimum-jerk move
  double placement_deg = 10.0;    // σ of the random hand placement
  double mount_deg = 5.0;         // σ of the sensors' mounting rotations
  double variation = 0.1;         // participant-to-participant spread of targets (fraction)
};

// A participant drawn from `seed` (placement, mounting, variation, tremor).
SimulatedParticipant simulated_participant(std::uint64_t seed, const SimulatorSettings& s);

// The posture at time t (s) of a trial towards `target`, without noise or tremor.
Posture posture_at(const Posture& target, const SimulatedParticipant& who,
                   const SimulatorSettings& s, double t);

// One frame of sensor quaternions (index = station − 1): segment ⊗ mount, with tremor, noise
// and sign flips drawn from (seed, frame) so any frame can be recomputed on its own.
std::array<Quat, kStations> sensor_frame(const Posture& target, const SimulatedParticipant& who,
                                         const SimulatorSettings& s, double t, std::uint64_t seed,
                                         std::uint64_t frame);

// Derives independent seeds from one (splitmix64): mix_seed(a ^ mix_seed(b)) for a stream
// keyed by (a, b).
std::uint64_t mix_seed(std::uint64_t x);

// A plausible posture drawn from a seed (flexions 0..90°, small abductions).
Posture default_target(std::uint64_t seed);

// What a simulated hand performs for a movement whose protocol gives no target angles: drawn from
// the id's FNV-1a hash, the same on every machine and for every participant. The simulator's
// own motion, never shown to a participant as the movement's target.
Posture simulated_posture(std::string_view movement_id);

}  // namespace handlab::analysis
