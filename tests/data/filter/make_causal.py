"""Writes causal.json: a 2nd-order Butterworth low-pass run forward only, twice in cascade,
as scipy.signal does it, and its group delay at 0 Hz (scipy.signal.group_delay).

Run with Debian 12's python3-scipy (1.10) and python3-numpy:  /usr/bin/python3 make_causal.py
"""
import json

import numpy as np
from scipy import signal

cases = []
rng = np.random.default_rng(17)
for fs, fc in ((100.0, 5.0), (240.0, 5.0), (240.0, 10.0)):
    n = 400
    t = np.arange(n) / fs
    x = 0.7 + 0.4 * np.sin(2 * np.pi * 1.3 * t) + 0.05 * rng.standard_normal(n)
    b, a = signal.butter(2, fc, fs=fs)
    zi = signal.lfilter_zi(b, a)
    once, _ = signal.lfilter(b, a, x, zi=zi * x[0])
    twice, _ = signal.lfilter(b, a, once, zi=zi * once[0])
    _, delay = signal.group_delay((b, a), w=[0.0], fs=fs)
    cases.append({"fs": fs, "cutoff_hz": fc, "x": x.tolist(), "once": once.tolist(),
                  "twice": twice.tolist(), "dc_group_delay_samples": float(delay[0])})

about = ("scipy.signal.lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0]) with b, a = butter(2, "
         "cutoff_hz, fs=fs); 'twice' runs it again on 'once' (zi scaled by once[0]); "
         "dc_group_delay_samples = scipy.signal.group_delay((b, a), w=[0]) of one filter")
with open("causal.json", "w") as f:
    json.dump({"about": about, "cases": cases}, f)
