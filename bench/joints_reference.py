#!/usr/bin/python3
"""`handlab joints` done with pandas + scipy, for timing and for checking HandLab's output.

usage: joints_reference.py IN.csv HANDLAB_OUT.csv [--filter-hz 5] [--rate 100]

Reads the long CSV (SPEC §8), computes the joint quaternions conj(parent) * child (w >= 0), their
rotation vectors, filters them per trial with scipy.signal.filtfilt (butter order 2), maps back and
takes as_euler('XZY'), then compares with HandLab's output row by row. Prints JSON: the seconds the
reference took and the largest differences.
"""
import argparse
import json
import time

import numpy as np
import pandas as pd
from scipy import signal
from scipy.spatial.transform import Rotation

JOINTS = [("T_CMC", 1, 2), ("T_MCP", 2, 3), ("T_IP", 3, 4), ("I_MCP", 1, 5), ("I_PIP", 5, 6),
          ("I_DIP", 6, 7), ("M_MCP", 1, 8), ("M_PIP", 8, 9), ("M_DIP", 9, 10), ("R_MCP", 1, 11),
          ("R_PIP", 11, 12), ("R_DIP", 12, 13), ("L_MCP", 1, 14), ("L_PIP", 14, 15),
          ("L_DIP", 15, 16)]


def reference(path, filter_hz, rate):
    d = pd.read_csv(path, dtype={"participant": str, "movement": str})
    d = d.sort_values(["participant", "movement", "trial", "frame", "station"], kind="stable")
    q = d[["qx", "qy", "qz", "qw"]].to_numpy().reshape(-1, 16, 4)  # scipy order x, y, z, w
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    keys = d[["participant", "movement", "trial"]].to_numpy()[::16]
    frames = q.shape[0]
    parent = Rotation.from_quat(q[:, [p - 1 for _, p, _ in JOINTS]].reshape(-1, 4))
    child = Rotation.from_quat(q[:, [c - 1 for _, _, c in JOINTS]].reshape(-1, 4))
    rel = parent.inv() * child
    v = rel.as_rotvec().reshape(frames, 45)
    if filter_hz:
        b, a = signal.butter(2, filter_hz, fs=rate)
        starts = np.flatnonzero(np.r_[True, (keys[1:] != keys[:-1]).any(axis=1), True])
        v = np.concatenate([signal.filtfilt(b, a, v[s:e], axis=0)
                            for s, e in zip(starts[:-1], starts[1:])])
    r = Rotation.from_rotvec(v.reshape(-1, 3))
    quat = r.as_quat()[:, [3, 0, 1, 2]]
    quat[quat[:, 0] < 0] *= -1
    return keys, quat, r.as_rotvec(), r.as_euler("XZY", degrees=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("input")
    ap.add_argument("handlab_output")
    ap.add_argument("--filter-hz", type=float)
    ap.add_argument("--rate", type=float, default=100.0)
    a = ap.parse_args()

    t0 = time.perf_counter()
    keys, quat, rotvec, euler = reference(a.input, a.filter_hz, a.rate)
    seconds = time.perf_counter() - t0

    h = pd.read_csv(a.handlab_output, dtype={"participant": str, "movement": str})
    h = h.sort_values(["participant", "movement", "trial", "frame"], kind="stable")
    hq = h[["qw", "qx", "qy", "qz"]].to_numpy()
    dq = np.minimum(np.abs(hq - quat).max(axis=1), np.abs(hq + quat).max(axis=1))
    de = np.abs((h[["roll", "yaw", "pitch"]].to_numpy() - euler + 180.0) % 360.0 - 180.0)
    print(json.dumps({
        "rows": int(len(h)), "reference_seconds": seconds,
        "max_abs_diff": {"quaternion": float(dq.max()),
                         "rotvec_rad": float(np.abs(h[["rx", "ry", "rz"]].to_numpy() - rotvec).max()),
                         "euler_deg": float(de.max())}}))


if __name__ == "__main__":
    main()
