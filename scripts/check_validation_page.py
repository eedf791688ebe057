#!/usr/bin/env python3
"""Check that docs/validation.md shows what the default NiAl run gives now.

usage: python3 scripts/check_validation_page.py recordings/nial_hot_pressing.csv [docs/validation.md]

Runs scripts/validation_claims.py on the run's CSV and fails (exit 1) when a line it prints is
not in the page, naming the lines: the page's table then no longer describes the code. The run
is the same bits on every machine and with any thread count, so the printed figures are too.
"""
import os, subprocess, sys

here = os.path.dirname(os.path.abspath(__file__))
if len(sys.argv) not in (2, 3):
    sys.exit(__doc__.strip().splitlines()[2])
page_path = sys.argv[2] if len(sys.argv) == 3 else os.path.join(here, "..", "docs", "validation.md")
claims = subprocess.run([sys.executable, os.path.join(here, "validation_claims.py"), sys.argv[1]],
                        check=True, capture_output=True, text=True).stdout
page = open(page_path, encoding="utf-8").read()
lines = [l.rstrip() for l in claims.splitlines() if l.strip()]
if not lines:
    sys.exit("validation_claims.py printed nothing")
missing = [l for l in lines if l not in page]
for l in missing:
    print(f"not in {page_path}: {l}")
print(f"validation page: {len(lines) - len(missing)} of {len(lines)} lines of the run's claims found")
sys.exit(1 if missing else 0)
