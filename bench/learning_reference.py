#!/usr/bin/python3
"""The learned models with scikit-learn (and PyTorch), for timing beside HandLab's (bench/run).

usage: learning_reference.py DIR

Reads the matrices learning_bench wrote to DIR/learn/ (untimed): the exponential maps of the
5 Hz filtered joints, the movement labels and the trial split. Times RandomForestClassifier
(100 trees, n_jobs=2, random_state=0) on every row, and its accuracy fitted on the split.
Prints JSON.
"""
import json
import sys
import time

import numpy as np
from sklearn.ensemble import RandomForestClassifier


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
    print(json.dumps(out))


if __name__ == "__main__":
    main()
