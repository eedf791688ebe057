#!/usr/bin/env python3
"""Two-thread speed-up against how far apart the host put the two cores.

Alternates `sinterdem bench pipelines/bench_dense_N.ron --threads 1` and `--threads 2` (separate
processes, the same steps) for a while; the two-thread run prints the core-to-core round trip it
timed (`bench::core_round_trip`). Prints every round, then the speed-ups grouped by round trip:
on this project's VMs the host keeps the two virtual cores near each other (about 100 ns) or far
apart (400-500 ns) for minutes at a time, and that decides whether two threads give 1.9x or
about 1.72x at 10^4 particles. Far apart each core keeps its full speed; the data the two
threads pass each other costs more (docs/performance.md, Threads).

    python3 scripts/thread_rounds.py [--minutes 10] [--n 10000] [--steps 1600]
                                     [--binary target/release/sinterdem] [--csv FILE]
"""

import argparse, csv, os, statistics, sys, time

from peer_rounds import run_sinterdem  # the same bench command and parsing

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# round trips from this many nanoseconds count as "far apart"
FAR = 250.0


def bench(binary, n, steps, threads):
    """ns per particle-step and the core-to-core round trip (ns; None with one thread)."""
    ns, _, _, _, trip = run_sinterdem(binary, n, steps, threads)
    return ns, float(trip) if trip else None


def summary(name, rows):
    if not rows:
        return f"{name}: no rounds"
    s = sorted(r[4] for r in rows)
    at_least = sum(x >= 1.7 for x in s) / len(s)
    return (f"{name}: {len(s)} rounds, speed-up median {statistics.median(s):.2f} "
            f"(range {s[0]:.2f}-{s[-1]:.2f}), {100 * at_least:.0f} % of rounds at least 1.7x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--n", type=int, default=10000, choices=[1751, 10000, 50000])
    ap.add_argument("--steps", type=int, default=1600)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target/release/sinterdem"))
    ap.add_argument("--csv", help="write every round to this CSV")
    a = ap.parse_args()
    if not os.access(a.binary, os.X_OK):
        sys.exit(f"no sinterdem binary at {a.binary}: cargo build --release")
    rows = []  # (clock, round trip ns, 1 thread ns, 2 threads ns, speed-up)
    end = time.time() + 60 * a.minutes
    while time.time() < end:
        one, _ = bench(a.binary, a.n, a.steps, 1)
        two, trip = bench(a.binary, a.n, a.steps, 2)
        rows.append((time.strftime("%H:%M:%S"), trip, one, two, one / two))
        apart = f"{trip:.0f} ns apart" if trip is not None else "not timed (a busy machine)"
        print(f"{rows[-1][0]} cores {apart}: 1 thread {one:.1f} ns, "
              f"2 threads {two:.1f} ns, speed-up {one / two:.2f}", flush=True)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["clock", "core_round_trip_ns", "one_thread_ns", "two_threads_ns", "speed_up"])
            w.writerows(r[:1] + ("" if r[1] is None else r[1],) + r[2:] for r in rows)
    print()
    print(summary(f"cores near (round trip below {FAR:.0f} ns)",
                  [r for r in rows if r[1] is not None and r[1] < FAR]))
    print(summary(f"cores far apart (from {FAR:.0f} ns)",
                  [r for r in rows if r[1] is not None and r[1] >= FAR]))
    untimed = [r for r in rows if r[1] is None]
    if untimed:
        print(summary("round trip not timed", untimed))
    print(summary("all", rows))


if __name__ == "__main__":
    main()
