#!/usr/bin/env python3
"""Which mechanisms move the radial stress toward zero during the hold (the paper's figure 12).

Runs the default NiAl pipeline and one variant per mechanism (`--set` overrides), reads each
run's CSV, and prints a Markdown table of σ_rr/σ_zz and the relative density at the end of
compaction, heating, sintering and cooling; writes every figure to a CSV and the ratio's curve
of every variant to an SVG (no plotting library needed).

usage: python3 scripts/figure12_study.py [--binary target/release/sinterdem] [--threads 2]
                                         [--csv bench/figure12_study.csv]
                                         [--svg docs/img/figure12_study.svg] [--only NAME,…]
"""
import argparse, csv, os, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PIPELINE = os.path.join(ROOT, "pipelines/nial_hot_pressing.ron")
PHASES = ["compaction", "heating", "sintering", "cooling"]

# (name, what it changes, overrides)
VARIANTS = [
    ("default", "Table 1 and the pipeline's assumptions", []),
    ("stiffness ×0.3", "k_n = 3e4 N/m", ["material.contact_stiffness=3.0e4"]),
    ("stiffness ×3", "k_n = 3e5 N/m", ["material.contact_stiffness=3.0e5"]),
    ("particles ×0.5", "radii 3–5 µm in a 100 µm die (same count)",
     ["powder.radius=Uniform(min: 3.0e-6, max: 5.0e-6)", "container=Die(diameter: 100.0e-6)"]),
    ("Q = 200 kJ/mol", "activation energy", ["material.boundary_diffusion.activation_energy=2.0e5"]),
    ("Q = 400 kJ/mol", "activation energy", ["material.boundary_diffusion.activation_energy=4.0e5"]),
    ("15 MPa", "half the applied pressure",
     ["phases.1.pressure=15.0e6"]),
    ("friction 0.3", "particle friction only", ["material.friction=0.3"]),
    ("die-wall friction 0.2", "wall friction only", ["material.wall_friction=0.2"]),
    ("neck viscosity 1", "necks resist sliding (η_t = 1)", ["material.neck_viscosity=1.0"]),
    ("neck viscosity 0.1", "necks resist sliding (η_t = 0.1)", ["material.neck_viscosity=0.1"]),
    ("neck viscosity 0.01", "necks resist sliding weakly (η_t = 0.01)", ["material.neck_viscosity=0.01"]),
    ("all friction", "friction 0.3, wall 0.2, η_t = 1 (pipelines/nial_hot_pressing_friction.ron)",
     ["material.friction=0.3", "material.wall_friction=0.2", "material.neck_viscosity=1.0"]),
    ("expansion, graphite die", "α = 15e-6 /K powder, 5e-6 /K die",
     ["material.thermal_expansion=1.5e-5", "container=Die(diameter: 200.0e-6, thermal_expansion: 5.0e-6)"]),
    ("coarse mass scaling", "period fraction 0.126 (10× the default's)",
     ["integrator.mass_scaling=Auto(period_fraction: 0.126)"]),
]


def run(binary, threads, overrides, out):
    cmd = [binary, "run", PIPELINE, "--quiet", "--threads", str(threads), "--out", out,
           "--set", "record.mcap=false", "--set", "record.rerun=false", "--set", "record.plots=false"]
    for o in overrides:
        cmd += ["--set", o]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return None, r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
    rows = list(csv.DictReader(open(os.path.join(out, "nial_hot_pressing.csv"))))
    return rows, None


def ratio(r):
    axial = float(r["stress_axial"])
    return float(r["stress_radial"]) / axial if axial != 0 else float("nan")


def svg(curves, path):
    """σ_rr/σ_zz against time (min) for every variant, as a small SVG."""
    w, h, m = 900, 520, 60
    t_max = max(t for c in curves.values() for t, _ in c)
    y_lo, y_hi = 0.0, 1.2
    x = lambda t: m + (w - 2 * m) * t / t_max
    y = lambda v: h - m - (h - 2 * m) * (min(max(v, y_lo), y_hi) - y_lo) / (y_hi - y_lo)
    colours = ["#000000", "#1f77b4", "#aec7e8", "#ff7f0e", "#2ca02c", "#98df8a", "#d62728",
               "#9467bd", "#c5b0d5", "#8c564b", "#c49c94", "#e377c2", "#7f7f7f", "#bcbd22"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h + 20 * len(curves) // 2}" '
           f'font-family="sans-serif" font-size="12">',
           f'<rect width="100%" height="100%" fill="white"/>',
           f'<text x="{w / 2}" y="25" text-anchor="middle" font-size="15">σ_rr / σ_zz of the NiAl run and its variants</text>']
    for k in range(7):
        v = y_lo + k * 0.2
        out.append(f'<line x1="{m}" x2="{w - m}" y1="{y(v)}" y2="{y(v)}" stroke="#ddd"/>'
                   f'<text x="{m - 8}" y="{y(v) + 4}" text-anchor="end">{v:.1f}</text>')
    for k in range(0, int(t_max // 10) + 1):
        t = 10 * k
        out.append(f'<text x="{x(t)}" y="{h - m + 18}" text-anchor="middle">{t}</text>')
    out.append(f'<text x="{w / 2}" y="{h - m + 38}" text-anchor="middle">process time [min]</text>')
    for i, (name, pts) in enumerate(curves.items()):
        c = colours[i % len(colours)]
        d = " ".join(f"{x(t):.1f},{y(v):.1f}" for t, v in pts if v == v)
        out.append(f'<polyline fill="none" stroke="{c}" stroke-width="{2.5 if i == 0 else 1.3}" points="{d}"/>')
        lx, ly = m + (i % 2) * (w - 2 * m) / 2, h + 5 + 20 * (i // 2)
        out.append(f'<line x1="{lx}" x2="{lx + 25}" y1="{ly}" y2="{ly}" stroke="{c}" stroke-width="2"/>'
                   f'<text x="{lx + 32}" y="{ly + 4}">{name}</text>')
    out.append("</svg>")
    open(path, "w").write("\n".join(out))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--binary", default=os.path.join(ROOT, "target/release/sinterdem"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--csv")
    ap.add_argument("--svg")
    ap.add_argument("--only", help="comma-separated variant names")
    a = ap.parse_args()
    chosen = [v for v in VARIANTS if not a.only or v[0] in a.only.split(",")]
    table, curves = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for k, (name, what, overrides) in enumerate(chosen):
            rows, err = run(a.binary, a.threads, overrides, os.path.join(tmp, str(k)))
            if rows is None:
                print(f"{name}: failed: {err}", file=sys.stderr)
                table.append((name, what, None))
                continue
            ends = {}
            for r in rows:
                ends[r["phase"]] = r
            table.append((name, what, {p: (ratio(ends[p]), float(ends[p]["relative_density"]))
                                       for p in PHASES if p in ends}))
            curves[name] = [(float(r["time"]) / 60, ratio(r)) for r in rows if r["phase"] in PHASES]
            print(f"{name}: done", file=sys.stderr, flush=True)
    print("| variant | changes | σ_rr/σ_zz end of compaction / heating / hold / cooling | density end of compaction / heating / hold / cooling |")
    print("|---|---|---|---|")
    for name, what, e in table:
        if e is None:
            print(f"| {name} | {what} | failed | |")
            continue
        rs = " / ".join(f"{e[p][0]:.2f}" for p in PHASES)
        ds = " / ".join(f"{e[p][1]:.3f}" for p in PHASES)
        print(f"| {name} | {what} | {rs} | {ds} |")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            wr = csv.writer(f)
            wr.writerow(["variant", "overrides"] + [f"ratio_{p}" for p in PHASES] + [f"density_{p}" for p in PHASES])
            for (name, what, e), (_, _, ov) in zip(table, chosen):
                if e:
                    wr.writerow([name, ";".join(ov)] + [e[p][0] for p in PHASES] + [e[p][1] for p in PHASES])
    if a.svg and curves:
        svg(curves, a.svg)


if __name__ == "__main__":
    main()
