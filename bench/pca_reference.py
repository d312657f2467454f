#!/usr/bin/python3
"""The `pca` job done with numpy/scipy/scikit-learn, for timing beside HandLab's (bench/run).

usage: pca_reference.py DIR HANDLAB_JSON

On DIR/recording.long.csv (read untimed): per trial the joint quaternions conj(parent) * child,
their rotation vectors low-passed with filtfilt (butter 2, 5 Hz) and mapped back; per joint the
Markley mean, hemispherised, log(conj(mu) * q); sklearn PCA().fit; reconstruction with k = 1..6
and its angle RMSE (SPEC eq. 6). Timed on the first participant and on everyone pooled (best of
3). Prints JSON: seconds, and the largest differences from HandLab's figures.
"""
import json
import sys
import time

import numpy as np
import pandas as pd
from scipy import signal
from scipy.spatial.transform import Rotation
from sklearn.decomposition import PCA

JOINTS = [(1, 2), (2, 3), (3, 4), (1, 5), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10), (1, 11),
          (11, 12), (12, 13), (1, 14), (14, 15), (15, 16)]


def pca_job(q, keys):
    """q: frames × 16 × (x, y, z, w); keys: frames × (participant, movement, trial)."""
    frames = q.shape[0]
    parent = Rotation.from_quat(q[:, [p - 1 for p, _ in JOINTS]].reshape(-1, 4))
    child = Rotation.from_quat(q[:, [c - 1 for _, c in JOINTS]].reshape(-1, 4))
    v = (parent.inv() * child).as_rotvec().reshape(frames, 45)
    b, a = signal.butter(2, 5.0, fs=100.0)
    starts = np.flatnonzero(np.r_[True, (keys[1:] != keys[:-1]).any(axis=1), True])
    v = np.concatenate([signal.filtfilt(b, a, v[s:e], axis=0) for s, e in zip(starts[:-1], starts[1:])])
    joints = Rotation.from_rotvec(v.reshape(-1, 3)).as_quat().reshape(frames, 15, 4)
    x = np.empty((frames, 45))
    mus = []
    for j in range(15):
        col = joints[:, j, :]
        w, vec = np.linalg.eigh(col.T @ col)
        mu = vec[:, -1] * np.sign(vec[3, -1])  # w > 0
        col = np.where((col @ mu)[:, None] < 0, -col, col)
        joints[:, j, :] = col
        mus.append(Rotation.from_quat(mu))
        x[:, 3 * j:3 * j + 3] = (mus[j].inv() * Rotation.from_quat(col)).as_rotvec()
    pca = PCA().fit(x)
    rmse = []
    for k in range(1, 7):
        e = pca.components_[:k]
        r = (x - pca.mean_) @ e.T @ e + pca.mean_
        err = 0.0
        for j in range(15):
            qh = mus[j] * Rotation.from_rotvec(r[:, 3 * j:3 * j + 3])
            err += np.sum((Rotation.from_quat(joints[:, j, :]).inv() * qh).magnitude() ** 2)
        rmse.append(float(np.degrees(np.sqrt(err / (frames * 15)))))
    return pca.explained_variance_ratio_, rmse


def main():
    d = pd.read_csv(sys.argv[1] + "/recording.long.csv", dtype={"participant": str, "movement": str})
    d = d.sort_values(["participant", "movement", "trial", "frame", "station"], kind="stable")
    q = d[["qx", "qy", "qz", "qw"]].to_numpy().reshape(-1, 16, 4)
    keys = d[["participant", "movement", "trial"]].to_numpy()[::16]
    ours = json.loads(sys.argv[2])
    out = {}
    first = keys[:, 0] == keys[0, 0]
    for name, rows in (("participant", first), ("pooled", np.ones(len(keys), bool))):
        best = 1e300
        for _ in range(3):
            t0 = time.perf_counter()
            evr, rmse = pca_job(q[rows], keys[rows])
            best = min(best, time.perf_counter() - t0)
        out[name] = {"seconds": best,
                     "evr_max_abs_diff": float(np.abs(evr - ours[name]["explained_variance_ratio"]).max()),
                     "rmse_max_abs_diff_deg": float(np.abs(np.array(rmse) - ours[name]["reconstruction_rmse_deg"]).max())}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
