#!/usr/bin/python3
"""The learned models with scikit-learn (and PyTorch), for timing beside HandLab's (bench/run).

usage: learning_reference.py DIR

Reads the matrices learning_bench wrote to DIR/learn/ (untimed): the exponential maps of the
5 Hz filtered joints, the movement labels, the trial split and the hemispherised joint
quaternions. Times RandomForestClassifier (100 trees, n_jobs=2, random_state=0) on every row,
and its accuracy fitted on the split; an epoch of the deep quaternion autoencoder in PyTorch
(CPU, 2 threads, float32, Adam lr 1e-3, batch 256), and the MSE after 3 epochs; the
sensor-reduction network as MLPRegressor (20 logistic units, Adam lr 0.01, batch 256, 30
epochs) on the paper's six joints. Prints JSON.
"""
import json
import sys
import time

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
import warnings

JOINTS = ["T_CMC", "T_MCP", "T_IP", "I_MCP", "I_PIP", "I_DIP", "M_MCP", "M_PIP", "M_DIP",
          "R_MCP", "R_PIP", "R_DIP", "L_MCP", "L_PIP", "L_DIP"]
SIX = ["T_IP", "I_MCP", "I_PIP", "M_MCP", "L_MCP", "L_PIP"]


def autoencoder(quat):
    import torch
    torch.set_num_threads(2)
    torch.manual_seed(0)
    x = torch.from_numpy(quat)
    net = torch.nn.Sequential(
        torch.nn.Linear(60, 40), torch.nn.Tanh(), torch.nn.Linear(40, 20), torch.nn.Tanh(),
        torch.nn.Linear(20, 3), torch.nn.Linear(3, 20), torch.nn.Tanh(), torch.nn.Linear(20, 40),
        torch.nn.Tanh(), torch.nn.Linear(40, 60))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    loss_fn = torch.nn.MSELoss()
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        order = torch.randperm(len(x))
        for start in range(0, len(x), 256):
            batch = x[order[start:start + 256]]
            opt.zero_grad()
            loss = loss_fn(net(batch), batch)
            loss.backward()
            opt.step()
        times.append(time.perf_counter() - t0)
    with torch.no_grad():
        mse = float(loss_fn(net(x), x))
    return {"epoch_seconds": min(times), "epochs": 3, "mse": mse, "torch": torch.__version__}


def sensor_net(x, test):
    cols = lambda names: [3 * JOINTS.index(j) + k for j in names for k in range(3)]
    xi, xo = cols(SIX), cols([j for j in JOINTS if j not in SIX])
    net = MLPRegressor(hidden_layer_sizes=(20,), activation="logistic", solver="adam",
                       learning_rate_init=0.01, batch_size=256, max_iter=30, tol=0,
                       n_iter_no_change=1000, random_state=0)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        net.fit(x[~test][:, xi], x[~test][:, xo])
    seconds = time.perf_counter() - t0
    err = net.predict(x[test][:, xi]) - x[test][:, xo]
    return {"fit_seconds": seconds, "epochs": 30, "test_mse": float((err ** 2).mean())}


def main():
    d = sys.argv[1] + "/learn/"
    x = np.fromfile(d + "x.f32", dtype=np.float32).reshape(-1, 45)
    y = np.fromfile(d + "y.i32", dtype=np.int32)
    test = np.fromfile(d + "test.u8", dtype=np.uint8).astype(bool)
    out = {"rows": len(y)}
    t0 = time.perf_counter()
    forest = RandomForestClassifier(n_estimators=100, n_jobs=2, random_state=0).fit(x, y)
    fit = time.perf_counter() - t0
    nodes = sum(t.tree_.node_count for t in forest.estimators_)
    t0 = time.perf_counter()
    split = RandomForestClassifier(n_estimators=100, n_jobs=2, random_state=0).fit(x[~test], y[~test])
    split_fit = time.perf_counter() - t0
    out["forest"] = {"fit_seconds": fit, "nodes": int(nodes), "split_fit_seconds": split_fit,
                     "accuracy": float((split.predict(x[test]) == y[test]).mean())}
    out["sensor_net"] = sensor_net(x.astype(np.float64), test)
    try:
        out["autoencoder"] = autoencoder(np.fromfile(d + "quat.f32", dtype=np.float32).reshape(-1, 60))
    except ImportError:
        out["autoencoder"] = None  # python3-torch is not installed
    print(json.dumps(out))


if __name__ == "__main__":
    main()
