"""The Python client against a running server (ctest clients.python), with Debian's python3:
installs clients/python as the README says (pip, offline, Debian's setuptools), runs its tests
(clients/python/tests) and the PCA example on the reference study, whose explained variance
must be scikit-learn's (tests/data/reference-2p/reference-2p.oracle.json).
    /usr/bin/python3 tests/clients/python_client.py HANDLAB_BINARY"""

import json
import os
import shutil
import subprocess
import sys
import tempfile

from live_server import LiveServer

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "tests", "data")


def install(target):
    # From a copy: pip builds in the source tree, which is to stay clean.
    source = os.path.join(target, "source")
    shutil.copytree(os.path.join(ROOT, "clients", "python"), source)
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index",
                    "--no-build-isolation", "--quiet", "--target", os.path.join(target, "site"),
                    source], check=True, env={**os.environ, "PIP_ROOT_USER_ACTION": "ignore"})
    shutil.rmtree(source)
    site = os.path.join(target, "site")
    for f in ("__init__.py", "client.py", "py.typed"):  # the package and its type marker
        if not os.path.isfile(os.path.join(site, "handlab", f)):
            raise RuntimeError(f"pip did not install handlab/{f}")
    return site


def main():
    with tempfile.TemporaryDirectory() as tmp, LiveServer(sys.argv[1]) as server:
        site = install(tmp)
        env = {**os.environ, "PYTHONPATH": site, "HANDLAB_URL": server.url,
               "HANDLAB_TOKEN": server.tokens["admin"],
               "HANDLAB_VIEWER_TOKEN": server.tokens["viewer"], "HANDLAB_TEST_DATA": DATA}
        tests = subprocess.run([sys.executable, "-m", "unittest", "discover", "-v", "-s",
                                os.path.join(ROOT, "clients", "python", "tests")], env=env)
        if tests.returncode:
            return 1

        example = subprocess.run(
            [sys.executable, os.path.join(ROOT, "examples", "python", "pca_explained_variance.py"),
             server.url, server.tokens["admin"],
             os.path.join(DATA, "reference-2p", "reference-2p.wide.csv.gz")],
            env=env, capture_output=True, text=True, cwd=tmp)
        print(example.stdout, example.stderr, sep="\n")
        if example.returncode:
            return 1
        with open(os.path.join(DATA, "reference-2p", "reference-2p.oracle.json")) as f:
            want = json.load(f)["pca_pooled"]["pca"]["explained_variance_ratio"]
        got = [float(line.split()[1]) for line in example.stdout.splitlines()
               if line.startswith("PC")]
        if len(got) != len(want) or any(abs(g - w) > 1e-8 for g, w in zip(got, want)):
            print(f"the example's explained variance is not scikit-learn's:\n{got}\n{want}")
            return 1
        print(f"the example reproduces scikit-learn's explained variance ratio ({len(got)} PCs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
