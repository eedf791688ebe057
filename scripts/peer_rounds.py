#!/usr/bin/env python3
"""The kernel benchmark against LAMMPS, measured in the same run (bench/CASE.md).

Each round runs, for every size, LAMMPS (single thread, the deck bench/peers/in.lammps on the
same start as sinterdem: bench/data/dense_N.csv written as a LAMMPS data file) and then
`sinterdem bench pipelines/bench_dense_N.ron` with each thread count; M steps after 100 untimed
ones, nanoseconds per particle-step. Machines here are noisy, so the table gives the fastest of
the rounds, the range, and the ratio within each round; the raw figures go to a CSV.

With --friction both codes run the case with Coulomb friction 0.3 and a tangential spring with
history (bench/peers/in.lammps_friction, pipelines/bench_dense_friction_N.ron).

usage: python3 scripts/peer_rounds.py [--rounds 3] [--sizes 1751,10000,50000] [--threads 1,2]
                                      [--binary target/release/sinterdem] [--lmp lmp]
                                      [--csv FILE] [--friction]
LAMMPS: `apt-get install lammps` (Debian's package, stable 29Sep2021).
"""
import argparse, csv, os, re, shutil, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = {1751: 5000, 10000: 800, 50000: 150}  # bench/CASE.md
WARM = 100
DENSITY = 5910.0


def lammps_data(n, path):
    """bench/data/dense_N.csv (x,y,z,r,vx,vy,vz, SI; the side in the first line) as a LAMMPS
    data file for atom_style sphere: id type diameter density x y z, then the velocities."""
    lines = open(os.path.join(ROOT, f"bench/data/dense_{n}.csv")).read().splitlines()
    side = re.search(r"side ([0-9.eE+-]+) m", lines[0])
    if not side:
        sys.exit(f"bench/data/dense_{n}.csv: the first line names no 'side … m'")
    side = side.group(1)
    rows = [l.split(",") for l in lines[1:] if l and not l.startswith(("#", "x"))]
    if len(rows) != n:
        sys.exit(f"bench/data/dense_{n}.csv: {len(rows)} particles, expected {n}")
    with open(path, "w") as f:
        f.write(f"sinterdem kernel benchmark N={n} (bench/data/dense_{n}.csv)\n\n")
        f.write(f"{n} atoms\n1 atom types\n\n")
        for ax in "xyz":
            f.write(f"0.0 {side} {ax}lo {ax}hi\n")
        f.write("\nAtoms # sphere\n\n")
        for i, (x, y, z, r, *_) in enumerate(rows):
            f.write(f"{i + 1} 1 {2 * float(r)!r} {DENSITY!r} {x} {y} {z}\n")
        f.write("\nVelocities\n\n")
        for i, (*_, vx, vy, vz) in enumerate(rows):
            f.write(f"{i + 1} {vx} {vy} {vz} 0 0 0\n")


def run_lammps(lmp, data, n, m, friction=False):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    deck = "bench/peers/in.lammps_friction" if friction else "bench/peers/in.lammps"
    out = subprocess.run(
        [lmp, "-nocite", "-log", "none", "-in", os.path.join(ROOT, deck),
         "-var", "data", data, "-var", "M", str(m), "-var", "warm", str(WARM)],
        capture_output=True, text=True, env=env)
    loops = re.findall(r"^Loop time of ([0-9.eE+-]+)", out.stdout, re.M)
    if out.returncode != 0 or len(loops) < 2:
        sys.exit(f"LAMMPS failed for N = {n}:\n{out.stdout[-2000:]}{out.stderr[-2000:]}")
    # the last thermo line of the timed run: step atoms ke press ncontact
    blocks = out.stdout.split("\nStep")
    rows = [l.split() for l in blocks[-1].splitlines()[1:] if re.match(r"^\s*\d+\s", l)]
    contacts = int(float(rows[-1][4])) if rows else -1
    return float(loops[1]) * 1e9 / (n * m), contacts


def run_sinterdem(binary, n, m, threads, friction=False):
    case = f"bench_dense_friction_{n}" if friction else f"bench_dense_{n}"
    out = subprocess.run(
        [binary, "bench", os.path.join(ROOT, f"pipelines/{case}.ron"),
         "--steps", str(m), "--threads", str(threads)],
        capture_output=True, text=True)
    line = next((l for l in out.stdout.splitlines() if " ns per particle-step" in l), None)
    if out.returncode != 0 or line is None:
        sys.exit(f"sinterdem bench failed for N = {n}:\n{out.stdout}{out.stderr}")
    ns = float(line.split(" ns per particle-step")[0].split()[-1])
    contacts = int(re.search(r"(\d+) contacts", line).group(1))
    kernel = line.rsplit("pair kernel ", 1)[-1].strip()
    cpu = next((l.split("processor: ", 1)[1].strip() for l in out.stdout.splitlines()
                if l.startswith("  processor: ")), "unknown processor")
    # with more than one thread: how far apart the host put the cores (ns), else ""
    trip = re.search(r"core-to-core round trip: ([0-9.]+) ns", out.stdout)
    return ns, contacts, kernel, cpu, trip.group(1) if trip else ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--sizes", default="1751,10000,50000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--binary", default=os.path.join(ROOT, "target/release/sinterdem"))
    ap.add_argument("--lmp", default="lmp")
    ap.add_argument("--csv", help="write every measurement to this CSV")
    ap.add_argument("--friction", action="store_true",
                    help="the case with friction (tangential springs with history, mu = 0.3)")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    threads = [int(t) for t in a.threads.split(",")]
    if any(n not in STEPS for n in sizes):
        sys.exit(f"--sizes: the benchmark case has N = {', '.join(map(str, STEPS))}")
    if shutil.which(a.lmp) is None:
        sys.exit(f"no LAMMPS executable '{a.lmp}': apt-get install lammps, or --lmp PATH")
    if not os.access(a.binary, os.X_OK):
        sys.exit(f"no sinterdem binary at {a.binary}: cargo build --release")
    measured = []  # (round, N, M, code, threads, ns, contacts, kernel, round trip ns)
    cpu = None  # as `sinterdem bench` names it
    with tempfile.TemporaryDirectory() as tmp:
        data = {}
        for n in sizes:
            data[n] = os.path.join(tmp, f"dense_{n}.data")
            lammps_data(n, data[n])
        for r in range(1, a.rounds + 1):
            for n in sizes:
                m = STEPS[n]
                ns, c = run_lammps(a.lmp, data[n], n, m, a.friction)
                measured.append((r, n, m, "lammps", 1, ns, c, "", ""))
                line = f"round {r} N {n}: LAMMPS {ns:.1f} ns ({c} contacts)"
                for t in threads:
                    ns_s, c_s, k, cpu, trip = run_sinterdem(a.binary, n, m, t, a.friction)
                    measured.append((r, n, m, "sinterdem", t, ns_s, c_s, k, trip))
                    line += f", sinterdem {t} thread{'s' if t > 1 else ''} {ns_s:.1f} ns ({k}, {c_s} contacts"
                    line += f", cores {trip} ns apart)" if trip else ")"
                print(line, flush=True)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["round", "n", "steps", "code", "threads", "ns_per_particle_step", "contacts", "kernel",
                        "core_round_trip_ns", "processor"])
            w.writerows(row + (cpu,) for row in measured)
    print(f"\nprocessor: {cpu}")
    heads = " | ".join(f"sinterdem, {t} thread{'s' if t > 1 else ''}" for t in threads)
    print(f"\n| N | M | LAMMPS | {heads} | ratio (fastest) | ratio within each round | contacts LAMMPS / sinterdem |")
    print("|---" * (6 + len(threads)) + "|")
    for n in sizes:
        lam = {r: ns for (r, nn, _, code, _, ns, _, _, _) in measured if nn == n and code == "lammps"}
        cells, per = [], {}
        for t in threads:
            own = {r: ns for (r, nn, _, code, tt, ns, _, _, _) in measured
                   if nn == n and code == "sinterdem" and tt == t}
            cells.append(f"{min(own.values()):.0f} ({min(own.values()):.0f}–{max(own.values()):.0f})")
            per[t] = own
        one = per[threads[0]]
        ratio = min(lam.values()) / min(one.values())
        within = " / ".join(f"{lam[r] / one[r]:.1f}×" for r in sorted(lam))
        cl = [c for (_, nn, _, code, _, _, c, _, _) in measured if nn == n and code == "lammps"][-1]
        cs = [c for (_, nn, _, code, _, _, c, _, _) in measured if nn == n and code == "sinterdem"][-1]
        print(f"| {n} | {STEPS[n]} | {min(lam.values()):.0f} ({min(lam.values()):.0f}–{max(lam.values()):.0f}) | "
              + " | ".join(cells) + f" | **{ratio:.2f}×** | {within} | {cl} / {cs} |")


if __name__ == "__main__":
    main()
