#!/usr/bin/env python3
"""A/B timing of two profile_steps binaries: ab.py A B [LAW] [SIMS] [STEPS].

Runs `B LAW SIMS batch` and `A ...` alternately five times (REPS) with
GEARDYN_PROFILE_STEPS=STEPS (5,000,000) and prints the medians in ns per batch
step and their ratio B/A. The wall time includes the setup (static
equilibria), some 10 ms of the runs' 1 s.
"""
import os
import statistics
import subprocess
import sys
import time

if len(sys.argv) < 3:
    sys.exit(__doc__)
a, b = sys.argv[1], sys.argv[2]
law = sys.argv[3] if len(sys.argv) > 3 else 'paper'
sims = sys.argv[4] if len(sys.argv) > 4 else '1,2,3,4'
n = int(sys.argv[5]) if len(sys.argv) > 5 else 5_000_000
reps = int(os.environ.get('REPS', '5'))
env = dict(os.environ, GEARDYN_PROFILE_STEPS=str(n))
times = {a: [], b: []}
for _ in range(reps):
    for binary in (a, b):
        t = time.perf_counter()
        subprocess.run([binary, law, sims, 'batch'], env=env, stdout=subprocess.DEVNULL, check=True)
        times[binary].append((time.perf_counter() - t) * 1e9 / n)
ma, mb = statistics.median(times[a]), statistics.median(times[b])
print(f'{law} {sims}: A {ma:.1f}  B {mb:.1f}  B/A {mb / ma:.4f}  (ns per batch step; '
      f'A {min(times[a]):.1f}..{max(times[a]):.1f}, B {min(times[b]):.1f}..{max(times[b]):.1f})')
