#!/usr/bin/env python3
"""Numbers of docs/validation.md from a NiAl run CSV: python3 scripts/validation_claims.py recordings/nial_hot_pressing.csv"""
import csv, sys
r = list(csv.DictReader(open(sys.argv[1])))
f = lambda x, k: float(x[k])
P = 30e6
def ph(name): return [x for x in r if x['phase'] == name]
print("| phase | samples | max abs(σzz + p_applied)/30 MPa | σzz at end (MPa) | σrr at end (MPa) | σrr/σzz at end | principal (MPa) at end | density at end |")
print("|---|---|---|---|---|---|---|---|")
for name in ['compaction','heating','sintering','cooling','unloading']:
    s = ph(name)
    dev = max(abs(f(x,'stress_zz') + f(x,'pressure'))/P for x in s)
    e = s[-1]
    print(f"| {name} | {len(s)} | {100*dev:.2f} % | {f(e,'stress_zz')/1e6:.2f} | {f(e,'stress_radial')/1e6:.2f} | {f(e,'stress_radial')/f(e,'stress_zz') if abs(f(e,'stress_zz'))>1e3 else float('nan'):.3f} | {f(e,'principal_1')/1e6:.2f}, {f(e,'principal_2')/1e6:.2f}, {f(e,'principal_3')/1e6:.2f} | {f(e,'relative_density'):.4f} |")
s = ph('sintering')
first = s[:18]
print()
print("early sintering (first 180 s): max |σzz + p|/p = %.2f %%, later: %.2f %%" % (100*max(abs(f(x,'stress_zz')+f(x,'pressure'))/P for x in first), 100*max(abs(f(x,'stress_zz')+f(x,'pressure'))/P for x in s[18:])))
h = ph('heating')
onset = [x for x in h if f(x,'temperature') >= 1000.0][0]
print("σrr/σzz: end of compaction %.3f, heating at onset (T=%.0f K) %.3f, end of heating %.3f, end of sintering %.3f, end of cooling %.3f" % (
  f(ph('compaction')[-1],'stress_radial')/f(ph('compaction')[-1],'stress_zz'), f(onset,'temperature'), f(onset,'stress_radial')/f(onset,'stress_zz'),
  f(h[-1],'stress_radial')/f(h[-1],'stress_zz'), f(s[-1],'stress_radial')/f(s[-1],'stress_zz'), f(ph('cooling')[-1],'stress_radial')/f(ph('cooling')[-1],'stress_zz')))
print("radial shrinkage: wall traction end compaction %.2f MPa, end sintering %.2f MPa; height %.1f → %.1f µm" % (f(ph('compaction')[-1],'wall_traction')/1e6, f(s[-1],'wall_traction')/1e6, f(ph('compaction')[-1],'height')*1e6, f(s[-1],'height')*1e6))
e = s[-1]
print("layers at end of sintering (bottom→top): axial", ", ".join("%.1f" % (f(e,f'layer{k}_axial')/1e6) for k in range(8)), "; density", ", ".join("%.3f" % f(e,f'layer{k}_density') for k in range(8)))
print("rings at end of sintering (axis→wall): axial", ", ".join("%.1f" % (f(e,f'ring{k}_axial')/1e6) for k in range(4)), "; radial", ", ".join("%.1f" % (f(e,f'ring{k}_radial')/1e6) for k in range(4)), "; density", ", ".join("%.3f" % f(e,f'ring{k}_density') for k in range(4)))
