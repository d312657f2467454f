#!/usr/bin/python3
"""Reference trees for HandLab's exact forest splits, from scikit-learn (issue 17 item 4).

Each case is a data set whose features have far more than 256 distinct values, and the
DecisionTreeClassifier scikit-learn grows on it (Gini, every feature tried, grown until pure: a
random forest's tree with bootstrap=False and max_features=None). scikit-learn breaks a tie between
equally good splits by its own random order of the features, which another implementation
cannot be asked to follow: a tree is kept only when every tie at a node is between splits that
part its rows alike (often at a node of a few rows, which several features separate alike,
maybe with the sides swapped), and those alternatives are listed per node (`tied_splits`). The trees' shapes are then the only
ones possible, and can be compared node for node.

Run with Debian 12's python3-sklearn (1.2) and python3-numpy:
    /usr/bin/python3 tests/data/forest/make_exact_trees.py > tests/data/forest/exact_trees.json
"""
import json
import sys

import numpy as np
import sklearn
from sklearn.tree import DecisionTreeClassifier

FEATURE_THRESHOLD = 1e-7  # sklearn/tree/_splitter.pyx


def midpoint(a, b):
    """scikit-learn's threshold between consecutive float32 values a < b."""
    t = np.float64(a) / 2.0 + np.float64(b) / 2.0
    return float(a) if t == b or np.isinf(t) else float(t)


def splits_of(x, y, classes):
    """Every split of a node's rows (x: rows × features float32, y: labels), best first, as
    (proxy, feature, threshold, rows going left). The proxy is Σ_k n_lk² / n_l + Σ_k n_rk² / n_r,
    scikit-learn's ordering of Gini splits."""
    out = []
    for f in range(x.shape[1]):
        order = np.argsort(x[:, f], kind="stable")
        v = x[order, f]
        onehot = np.eye(classes)[y[order]]
        left = np.cumsum(onehot, axis=0)[:-1]
        right = onehot.sum(axis=0) - left
        n_left = np.arange(1, len(v))
        valid = v[1:].astype(np.float64) > v[:-1].astype(np.float64) + FEATURE_THRESHOLD
        proxy = (left ** 2).sum(1) / n_left + (right ** 2).sum(1) / (len(v) - n_left)
        for i in np.nonzero(valid)[0]:
            out.append((proxy[i], f, midpoint(v[i], v[i + 1]), frozenset(order[: i + 1].tolist())))
    out.sort(key=lambda t: -t[0])
    return out


def alternatives(tree, x, y, classes):
    """Per split node, the other splits as good as scikit-learn's (within 1e-9 relatively) as
    [feature, threshold, whether its left rows are scikit-learn's left rows (else its right
    rows)]; None when one of them parts the rows otherwise: then the tree's shape depends on
    scikit-learn's random order of the features."""
    t = tree.tree_
    paths = tree.decision_path(x).tocsc()
    out = {}
    for node in range(t.node_count):
        if t.children_left[node] == -1:
            continue
        rows = paths[:, node].nonzero()[0]
        splits = splits_of(x[rows], y[rows], classes)
        best = splits[0][0]
        tied = [s for s in splits if s[0] >= best * (1 - 1e-9)]
        chosen = [s for s in tied if s[1] == t.feature[node] and s[2] == t.threshold[node]]
        if len(chosen) != 1:
            return None
        left = chosen[0][3]
        right = frozenset(range(len(rows))) - left
        if any(s[3] not in (left, right) for s in tied):
            return None
        others = [[int(s[1]), s[2], s[3] == left] for s in tied if s is not chosen[0]]
        if others:
            out[str(node)] = others
    return out


def case(name, about, x, y):
    x = x.astype(np.float32)
    classes = int(y.max()) + 1
    tree = DecisionTreeClassifier(criterion="gini", random_state=0).fit(x, y)
    ties = alternatives(tree, x, y, classes)
    if ties is None:
        return None
    distinct = [len(np.unique(x[:, f])) for f in range(x.shape[1])]
    assert min(distinct) > 256, distinct
    t = tree.tree_
    return {
        "name": name,
        "about": about,
        "X": [[float(v) for v in row] for row in x],
        "y": [int(v) for v in y],
        "distinct_values": distinct,
        "n_nodes": int(t.node_count),
        "children_left": t.children_left.tolist(),
        "children_right": t.children_right.tolist(),
        "feature": t.feature.tolist(),
        "threshold": t.threshold.tolist(),
        "impurity": t.impurity.tolist(),
        "weighted_n_node_samples": t.weighted_n_node_samples.tolist(),
        "value": t.value[:, 0, :].tolist(),
        "feature_importances": tree.feature_importances_.tolist(),
        "tied_splits": ties,
    }


def first_unambiguous(name, about, make):
    for seed in range(50):
        c = case(name, about + f" (numpy RandomState({seed}))", *make(np.random.RandomState(seed)))
        if c is not None:
            return c
    raise SystemExit(f"no unambiguous tree for {name}")


def quadrants(rng):
    x = rng.uniform(-1, 1, size=(600, 5))
    return x, (x[:, 0] > 0.3).astype(int) + 2 * (x[:, 1] > -0.2).astype(int)


def bands(rng):
    x = rng.normal(size=(800, 4))
    return x, np.clip(np.floor((x[:, 2] + 2) * 1.25), 0, 4).astype(int)


def oblique(rng):
    x = rng.normal(size=(400, 3))
    return x, (x[:, 0] + 0.5 * x[:, 1] > 0.1).astype(int)


def rings(rng):
    x = rng.uniform(-1, 1, size=(500, 4))
    return x, np.digitize(np.hypot(x[:, 0], x[:, 1]), [0.45, 0.8])


def scores(rng):
    x = rng.uniform(-1, 1, size=(400, 5))
    w = rng.normal(size=(5, 3))
    return x, np.argmax(x @ w, axis=1)


cases = [
    first_unambiguous("quadrants", "4 classes by the signs of x0 − 0.3 and x1 + 0.2; 3 noise features", quadrants),
    first_unambiguous("bands", "5 classes by bands of x2; 3 noise features", bands),
    first_unambiguous("oblique", "2 classes by x0 + x1/2 > 0.1: a staircase of splits", oblique),
    first_unambiguous("rings", "3 classes by rings of radius 0.45 and 0.8 in (x0, x1); 2 noise features", rings),
    first_unambiguous("scores", "3 classes by the largest of 3 random linear scores of 5 features", scores),
]
json.dump({
    "about": "scikit-learn DecisionTreeClassifier(criterion='gini', random_state=0) trees, written "
             "by tests/data/forest/make_exact_trees.py; X is float32 as scikit-learn sees it; "
             "nodes in scikit-learn's order (children_left/right −1 at a leaf; value: class counts)",
    "sklearn": sklearn.__version__,
    "numpy": np.__version__,
    "cases": cases,
}, sys.stdout)
