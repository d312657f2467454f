"""A HandLab server for the client tests: a new database in a temporary directory, a token of
each role made with `handlab token create` before it starts, `handlab serve --port 0`, and its
address read from what it prints. Stopped (SIGTERM, then SIGKILL) when the `with` ends."""

import os
import re
import subprocess
import tempfile
import threading


class LiveServer:
    def __init__(self, binary, *args):
        self.binary = binary
        self.args = args
        self.dir = tempfile.TemporaryDirectory(prefix="handlab-client-")
        self.db = os.path.join(self.dir.name, "h.sqlite")
        self.tokens = {}
        self.url = None
        self.process = None

    def __enter__(self):
        try:
            for role in ("admin", "viewer"):
                out = subprocess.run([self.binary, "token", "create", "--role", role, "--db", self.db,
                                      "--name", role], check=True, capture_output=True, text=True)
                self.tokens[role] = out.stdout.strip().splitlines()[-1]
            self.process = subprocess.Popen(
                [self.binary, "serve", "--db", self.db, "--port", "0", *self.args],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            found = threading.Event()

            def read():  # the server's output goes on to ours, so a failure shows its log
                for line in self.process.stdout:
                    print("server:", line, end="", flush=True)
                    m = re.search(r"listening on (http://[0-9.]+:[0-9]+)", line)
                    if m and not found.is_set():
                        self.url = m.group(1)
                        found.set()

            threading.Thread(target=read, daemon=True).start()
            if not found.wait(30):
                raise RuntimeError("the server did not say where it listens within 30 s")
            return self
        except BaseException:
            self.__exit__(None, None, None)
            raise

    def __exit__(self, *exc):
        if self.process and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.dir.cleanup()
