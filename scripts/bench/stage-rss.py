#!/usr/bin/env python3
"""Peak RSS per stage of one gen-dataset run of one shape (docs/PERFORMANCE.md, issue 16 at its
close): runs the command, samples the process's VmRSS and VmHWM (its peak so far, so no spike
between samples is missed) every 10 ms, and splits the samples by the stage seconds the run
reports, in MB of 10^6 bytes (OUT/stats/00000.json, one shape: load, clean, orient, normalise,
octree, label, one after the other from the start).

Usage: scripts/bench/stage-rss.py OUT BIN -i MESH ... -o OUT ...
"""
import json
import subprocess
import sys
import time

out, cmd = sys.argv[1], sys.argv[2:]
p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
t0, samples, hwm = time.time(), [], 0.0
while p.poll() is None:
    try:
        with open(f"/proc/{p.pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM"):
                    hwm = int(line.split()[1]) * 1024 / 1e6
                elif line.startswith("VmRSS"):
                    samples.append((time.time() - t0, hwm, int(line.split()[1]) * 1024 / 1e6))
    except OSError:
        pass
    time.sleep(0.01)
stages = json.load(open(f"{out}/stats/00000.json"))["stage_seconds"]
# A stage's peak: the highest VmHWM seen by the end of it, when the peak rose during it (else
# the highest RSS sampled in it); "end" is the RSS when it ended.
t, before = 0.0, 0.0
for k in ["load", "clean", "orient", "normalise", "octree", "label"]:
    lo, hi = t, t + stages.get(k, 0)
    w = [(h, r) for (x, h, r) in samples if lo <= x < hi]
    top = max((h for h, _ in w), default=0.0)
    peak = top if top > before else max((r for _, r in w), default=0.0)
    end = w[-1][1] if w else 0.0
    print(f"{k:9s} {lo:6.2f}-{hi:6.2f} s  peak {peak:7.0f} MB  end {end:7.0f} MB")
    t, before = hi, max(before, top)
print(f"exit {p.returncode}, peak RSS (VmHWM) {max(h for _, h, _ in samples):.0f} MB")
