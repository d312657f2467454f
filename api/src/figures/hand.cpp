// The hand drawing's geometry: nominal bones on the model of SPEC §1 and their forward kinematics.
#include <handlab/analysis/simulator.h>
#include <handlab/api/figures/figure.h>

namespace handlab::api::figures {

const std::vector<Bone>& hand_bones() {
  // REF is the dorsum from the wrist; the digits' first segments hang from REF's origin.
  static const std::vector<Bone> bones{
      {1, 0, {0, 0, 0}, 8.0},   {2, 0, {1.0, 2.6, -0.8}, 4.5}, {3, 2, {0, 0, 0}, 3.2},
      {4, 3, {0, 0, 0}, 2.6},   {5, 0, {8.5, 2.2, 0}, 4.6},    {6, 5, {0, 0, 0}, 2.6},
      {7, 6, {0, 0, 0}, 2.0},   {8, 0, {9.0, 0.2, 0}, 5.0},    {9, 8, {0, 0, 0}, 3.0},
      {10, 9, {0, 0, 0}, 2.2},  {11, 0, {8.5, -1.7, 0}, 4.7},  {12, 11, {0, 0, 0}, 2.8},
      {13, 12, {0, 0, 0}, 2.1}, {14, 0, {7.5, -3.4, 0}, 3.7},  {15, 14, {0, 0, 0}, 2.0},
      {16, 15, {0, 0, 0}, 1.9}};
  return bones;
}

std::vector<std::array<double, 6>> hand_points(const std::array<double, 21>& posture_deg,
                                               HandSize size) {
  const double along = size.length_cm / HandSize{}.length_cm;
  const double across = size.breadth_cm / HandSize{}.breadth_cm;
  analysis::Posture p;
  std::copy(posture_deg.begin(), posture_deg.end(), p.begin());
  const auto seg = analysis::segment_orientations(p, analysis::identity());
  std::vector<std::array<double, 6>> out(analysis::kStations);
  for (const Bone& b : hand_bones()) {
    const auto s = static_cast<std::size_t>(b.station - 1);
    const analysis::Vec3 offset(b.base[0] * along, b.base[1] * across, b.base[2] * along);
    analysis::Vec3 start;
    if (b.parent == 0) {
      start = analysis::rotate(seg[0], offset);
    } else {
      const auto& e = out[static_cast<std::size_t>(b.parent - 1)];
      start = analysis::Vec3(e[3], e[4], e[5]) +
              analysis::rotate(seg[static_cast<std::size_t>(b.parent - 1)], offset);
    }
    const analysis::Vec3 end =
        start + analysis::rotate(seg[s], analysis::Vec3(b.length * along, 0, 0));
    out[s] = {start[0], start[1], start[2], end[0], end[1], end[2]};
  }
  return out;
}

}  // namespace handlab::api::figures
