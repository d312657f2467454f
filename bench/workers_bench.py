"""bench/workers' driver, run by tests/support/with_postgres (HANDLAB_TEST_POSTGRES_HOST):
  workers_bench.py HANDLAB DIR WORKERS THREADS
imports DIR/study.long.csv once, then for each worker count: a copy of that database, a server
that runs no jobs, one pipeline run of DIR/core.pipeline.json per participant queued on it, and
that many `handlab worker --threads THREADS` started at once; prints the wall time until every
job has ended, the runs per hour, and how many jobs each worker ran."""
import collections
import json
import os
import subprocess
import sys
import time
import urllib.request

handlab, data, counts, threads = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
host = os.environ["HANDLAB_TEST_POSTGRES_HOST"]


def url(db):
    return f"postgresql://handlab@/{db}?host={host}"


def psql(sql):
    subprocess.run(["psql", "-q", "-h", host, "-U", "handlab", "-d", "postgres", "-c", sql],
                   check=True)


def call(port, token, method, path, body=None):
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", method=method,
                                 data=None if body is None else json.dumps(body).encode(),
                                 headers={"Authorization": f"Bearer {token}",
                                          "Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.load(r)


psql("CREATE DATABASE study")
start = time.monotonic()
subprocess.run([handlab, "import", f"{data}/study.long.csv", "--db", url("study")], check=True,
               stdout=subprocess.DEVNULL)
print(f"imported the paper-size study (216 000 frames) into PostgreSQL in "
      f"{time.monotonic() - start:.1f} s", flush=True)
token = subprocess.run([handlab, "token", "create", "--role", "analyst", "--db", url("study")],
                       check=True, capture_output=True, text=True).stdout.split()[-1]
pipeline = json.load(open(f"{data}/core.pipeline.json"))

print(f"{'workers':>7}{'runs':>6}{'jobs':>6}{'wall_s':>9}{'runs_per_h':>12}{'speed-up':>10}"
      f"{'attempts>1':>12}  jobs per worker", flush=True)
first = None
for n in [int(c) for c in counts.split(",")]:
    db = f"w{n}"
    psql(f"CREATE DATABASE {db} TEMPLATE study")
    server = subprocess.Popen([handlab, "serve", "--db", url(db), "--port", "0", "--no-worker"],
                              stdout=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    port = int(line[:line.index(" (database")].rsplit(":", 1)[1])
    participants = [p["code"] for p in call(port, token, "GET", "/api/v1/participants")["items"]]
    runs = [call(port, token, "POST", "/api/v1/pipeline-runs",
                 {"pipeline": pipeline, "participants": [p]})["id"] for p in participants]
    logs = [open(f"{data}/worker-{n}-{k}.log", "w") for k in range(n)]
    start = time.monotonic()
    workers = [subprocess.Popen([handlab, "worker", "--db", url(db), "--threads", threads],
                                stderr=log) for log in logs]
    while True:
        states = [call(port, token, "GET", f"/api/v1/pipeline-runs/{r}")["jobs"] for r in runs]
        jobs = [j for s in states for j in s]
        if all(j["status"] not in ("queued", "running") for j in jobs):
            break
        time.sleep(0.5)
    wall = time.monotonic() - start
    for w in workers:
        w.terminate()
        w.wait()
    ended = [call(port, token, "GET", f"/api/v1/jobs/{j['job_id']}") for j in jobs]
    server.terminate()
    server.wait()
    failed = [j["id"] for j in ended if j["status"] != "succeeded"]
    if failed:
        sys.exit(f"jobs {failed} did not succeed: see {data}/worker-{n}-*.log")
    per_worker = collections.Counter(j["worker"]["pid"] for j in ended)
    first = first or wall
    print(f"{n:>7}{len(runs):>6}{len(ended):>6}{wall:>9.1f}{3600 * len(runs) / wall:>12.1f}"
          f"{first / wall:>10.2f}{sum(j['attempts'] > 1 for j in ended):>12}  "
          f"{sorted(per_worker.values(), reverse=True)}", flush=True)
