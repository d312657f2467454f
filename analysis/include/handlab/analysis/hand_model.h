#pragma once
// The hand model of SPEC §1: 16 stations, 15 joints (fixed order), 21 display degrees of freedom.
#include <array>
#include <optional>
#include <string_view>

namespace handlab::analysis {

inline constexpr int kStations = 16;  // tracker ports 1..16
inline constexpr int kJoints = 15;
inline constexpr int kDisplayDofs = 21;

struct Station {
  int number;             // 1-based tracker port
  std::string_view name;  // e.g. "I_PP"
  std::string_view segment;
};

// The tables keep the layout of SPEC §1.
// clang-format off
inline constexpr std::array<Station, kStations> kStationTable{{
    {1, "REF", "hand dorsum over the 3rd metacarpal"},
    {2, "T_MC", "thumb metacarpal"},
    {3, "T_PP", "thumb proximal phalanx"},
    {4, "T_DP", "thumb distal phalanx"},
    {5, "I_PP", "index proximal phalanx"},
    {6, "I_MP", "index middle phalanx"},
    {7, "I_DP", "index distal phalanx"},
    {8, "M_PP", "middle proximal phalanx"},
    {9, "M_MP", "middle middle phalanx"},
    {10, "M_DP", "middle distal phalanx"},
    {11, "R_PP", "ring proximal phalanx"},
    {12, "R_MP", "ring middle phalanx"},
    {13, "R_DP", "ring distal phalanx"},
    {14, "L_PP", "little proximal phalanx"},
    {15, "L_MP", "little middle phalanx"},
    {16, "L_DP", "little distal phalanx"},
}};

struct Joint {
  std::string_view name;
  int parent;  // station number
  int child;   // station number
};

// Index i of this table is joint i+1 of SPEC §1; analysis arrays are always in this order.
inline constexpr std::array<Joint, kJoints> kJointTable{{
    {"T_CMC", 1, 2},  {"T_MCP", 2, 3},   {"T_IP", 3, 4},
    {"I_MCP", 1, 5},  {"I_PIP", 5, 6},   {"I_DIP", 6, 7},
    {"M_MCP", 1, 8},  {"M_PIP", 8, 9},   {"M_DIP", 9, 10},
    {"R_MCP", 1, 11}, {"R_PIP", 11, 12}, {"R_DIP", 12, 13},
    {"L_MCP", 1, 14}, {"L_PIP", 14, 15}, {"L_DIP", 15, 16},
}};
// clang-format on

// Which Euler XZY angle a display DoF is: roll (X) = rotation, yaw (Z) = abduction,
// pitch (Y) = flexion (SPEC §2).
enum class EulerAxis { roll, yaw, pitch };

struct DisplayDof {
  std::string_view name;  // SPEC §10 name, e.g. "T_CMC_flexion"
  int joint;              // 0-based index into kJointTable
  EulerAxis axis;
};

// J1..J21 in the paper's numbering (index i is J(i+1)).
// clang-format off
inline constexpr std::array<DisplayDof, kDisplayDofs> kDisplayDofTable{{
    {"T_CMC_flexion", 0, EulerAxis::pitch},   {"T_CMC_abduction", 0, EulerAxis::yaw},
    {"T_CMC_rotation", 0, EulerAxis::roll},   {"T_MCP_flexion", 1, EulerAxis::pitch},
    {"T_IP_flexion", 2, EulerAxis::pitch},    {"I_MCP_flexion", 3, EulerAxis::pitch},
    {"I_MCP_abduction", 3, EulerAxis::yaw},   {"I_PIP_flexion", 4, EulerAxis::pitch},
    {"I_DIP_flexion", 5, EulerAxis::pitch},   {"M_MCP_flexion", 6, EulerAxis::pitch},
    {"M_MCP_abduction", 6, EulerAxis::yaw},   {"M_PIP_flexion", 7, EulerAxis::pitch},
    {"M_DIP_flexion", 8, EulerAxis::pitch},   {"R_MCP_flexion", 9, EulerAxis::pitch},
    {"R_MCP_abduction", 9, EulerAxis::yaw},   {"R_PIP_flexion", 10, EulerAxis::pitch},
    {"R_DIP_flexion", 11, EulerAxis::pitch},  {"L_MCP_flexion", 12, EulerAxis::pitch},
    {"L_MCP_abduction", 12, EulerAxis::yaw},  {"L_PIP_flexion", 13, EulerAxis::pitch},
    {"L_DIP_flexion", 14, EulerAxis::pitch},
}};
// clang-format on

// Boresight stages (SPEC §3): stage 1 is REF and the four fingers, stage 2 the thumb.
inline constexpr bool in_boresight_stage(int stage, int station) {
  const bool thumb = station >= 2 && station <= 4;
  return stage == 2 ? thumb : !thumb;
}

constexpr std::optional<int> joint_index(std::string_view name) {
  for (int i = 0; i < kJoints; ++i)
    if (kJointTable[i].name == name) return i;
  return std::nullopt;
}

}  // namespace handlab::analysis
