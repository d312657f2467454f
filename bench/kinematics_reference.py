#!/usr/bin/python3
"""The same work as `kinematics_bench run`, in numpy/scipy, on the same joints.f64.

Times as_rotvec (log), from_rotvec (exp), as_euler('XZY') and per-trial filtfilt, then compares the
results with the C++ ones (cpp_*.f64) and prints JSON: timings and max abs differences.
"""
import json
import sys
import time

import numpy as np
from scipy import signal
from scipy.spatial.transform import Rotation

FRAMES_PER_TRIAL = 500
JOINTS = 15


def best(repeats, f):
    t = float("inf")
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        t = min(t, time.perf_counter() - t0)
    return t, out


def main(d, repeats=5):
    q = np.fromfile(f"{d}/joints.f64").reshape(-1, 4)  # w, x, y, z
    xyzw = q[:, [1, 2, 3, 0]].copy()
    frames = q.shape[0] // JOINTS
    b, a = signal.butter(2, 5.0, fs=100.0)

    t_log, v = best(repeats, lambda: Rotation.from_quat(xyzw).as_rotvec())
    t_exp, back = best(repeats, lambda: Rotation.from_rotvec(v).as_quat())
    t_euler, euler = best(repeats, lambda: Rotation.from_quat(xyzw).as_euler("XZY"))
    x = v.reshape(frames, 3 * JOINTS)

    def filt():
        return np.concatenate([signal.filtfilt(b, a, x[i:i + FRAMES_PER_TRIAL], axis=0)
                               for i in range(0, frames, FRAMES_PER_TRIAL)])
    t_filt, filtered = best(repeats, filt)

    cpp = {k: np.fromfile(f"{d}/cpp_{k}.f64") for k in ("log", "exp", "euler", "filtfilt")}
    back_wxyz = back[:, [3, 0, 1, 2]]
    diff_exp = np.minimum(np.abs(cpp["exp"].reshape(-1, 4) - back_wxyz).max(axis=1),
                          np.abs(cpp["exp"].reshape(-1, 4) + back_wxyz).max(axis=1)).max()
    print(json.dumps({
        "frames": frames, "log": t_log, "exp": t_exp, "euler": t_euler, "filtfilt": t_filt,
        "max_abs_diff": {
            "log": float(np.abs(cpp["log"].reshape(-1, 3) - v).max()),
            "exp": float(diff_exp),
            "euler": float(np.abs(cpp["euler"].reshape(-1, 3) - euler).max()),
            "filtfilt": float(np.abs(cpp["filtfilt"].reshape(frames, -1) - filtered).max()),
        }}))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 5)
