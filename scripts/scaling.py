#!/usr/bin/env python3
"""Cost growth: time per step and memory per particle from 10^3 to ~10^6 particles.

Replicates the benchmark packing bench/data/dense_1751.csv k×k×k times in its periodic box
(N = 1751 k³), runs `sinterdem bench` on each (100 untimed + STEPS timed steps, one thread) and
prints a table with the fitted exponent of time per step against N.
usage: python3 scripts/scaling.py [KMAX=8] [STEPS=100]
"""
import math, os, subprocess, sys, tempfile

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
kmax = int(sys.argv[1]) if len(sys.argv) > 1 else 8
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 100
lines = open(os.path.join(root, "bench/data/dense_1751.csv")).read().splitlines()
side = float(lines[0].split()[4])
rows = [l for l in lines[1:] if l and not l.startswith("#") and not l.startswith("x")]
binary = os.path.join(root, "target/release/sinterdem")
results = []
with tempfile.TemporaryDirectory() as tmp:
    for k in [1, 2, 3, 4, 6, 8]:
        if k > kmax:
            break
        csv = os.path.join(tmp, f"dense_k{k}.csv")
        with open(csv, "w") as f:
            f.write("x,y,z,r,vx,vy,vz\n")
            for a in range(k):
                for b in range(k):
                    for c in range(k):
                        for r in rows:
                            x, y, z, rad, vx, vy, vz = map(float, r.split(","))
                            f.write(f"{x + a * side!r},{y + b * side!r},{z + c * side!r},{rad!r},{vx!r},{vy!r},{vz!r}\n")
        L = k * side
        ron = os.path.join(tmp, f"scale_k{k}.ron")
        with open(ron, "w") as f:
            f.write(f"""Pipeline(name: "scale_k{k}",
  material: Material(name: "bench", density: 5910.0, contact_stiffness: 1.0e4, damping_ratio: 0.2),
  powder: File("{csv}"), container: PeriodicBox(size: ({L!r}, {L!r}, {L!r})),
  integrator: Integrator(time_step: Fixed(3.0e-9), mass_scaling: 1.0),
  phases: [Compaction(duration: {(steps + 200) * 3e-9!r}, contact: "kelvin_voigt")],
  record: Record(csv: false, plots: false))
""")
        out = subprocess.run([binary, "--threads", "1", "bench", ron, "--steps", str(steps)], capture_output=True, text=True)
        # the summary line (bench also prints the time by stage and the kernel timings)
        found = [l for l in out.stdout.splitlines() if " ns per particle-step" in l]
        if not found:
            sys.exit(f"sinterdem bench printed no timing for k = {k}:\n{out.stdout}{out.stderr}")
        line = found[0]
        n = 1751 * k ** 3
        ns = float(line.split(" ns per particle-step")[0].split()[-1])
        mem = line.split("peak memory ")[1].split()[0]
        results.append((n, ns, mem))
        print(f"N = {n:>8}: {ns:7.1f} ns per particle-step, {n * ns * 1e-6:9.2f} ms per step, peak {mem} bytes per particle", flush=True)
if len(results) > 1:
    xs = [math.log(n) for n, _, _ in results]
    ys = [math.log(n * ns) for n, ns, _ in results]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    print(f"time per step ∝ N^{slope:.3f}")
