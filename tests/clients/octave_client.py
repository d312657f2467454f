"""The MATLAB client against a running server (ctest clients.matlab), in Debian's GNU Octave:
clients/matlab/tests/run_tests.m lists participants, imports, runs a PCA job and reads joint
angles, whose numbers must be the reference pipeline's.
    /usr/bin/python3 tests/clients/octave_client.py HANDLAB_BINARY"""

import os
import subprocess
import sys

from live_server import LiveServer

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

with LiveServer(sys.argv[1]) as server:
    env = {**os.environ, "HANDLAB_URL": server.url, "HANDLAB_TOKEN": server.tokens["admin"],
           "HANDLAB_TEST_DATA": os.path.join(ROOT, "tests", "data")}
    run = subprocess.run(["octave-cli", "--norc", "--quiet",
                          os.path.join(ROOT, "clients", "matlab", "tests", "run_tests.m")], env=env)
sys.exit(run.returncode)
