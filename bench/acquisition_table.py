"""Prints acquisition_bench's JSON lines (standard input) as table rows labelled argv[1]."""
import json
import sys

label = sys.argv[1]
for line in sys.stdin:
    if not line.strip():
        continue
    r = json.loads(line)
    lat, store = r["latency_ms"], r["store_ms"]
    print(f"{label:<24}{r['trackers']:>9}{r['frames']:>10}{r['dropped']:>9}{r['failed']:>8}"
          f"{lat['p50']:>9.1f}{lat['p99']:>9.1f}{lat['steady_p99']:>11.1f}{lat['max']:>9.1f}"
          f"{store['p99']:>11.1f}"
          f"{r['host_cpu_us_per_frame']:>9.2f}")
