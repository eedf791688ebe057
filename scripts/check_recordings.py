#!/usr/bin/env python3
"""Checks recordings with the tools users replay them with (run by .ci/run).

usage: check_recordings.py DIR NAME

- `rerun rrd verify DIR/NAME.rrd` accepts the Rerun recording;
- the scalar series `stress/axial` and `process/relative_density`, read back through Rerun's
  Python dataframe API, match the CSV column by column;
- Python's `mcap` reader finds `/process`, `/particles` and `/phase` in DIR/NAME.mcap;
- `rerun mcap convert` of the MCAP yields Points3D (the particles, from PointCloud2).
"""
import csv
import subprocess
import sys
import tempfile
from pathlib import Path

import rerun.experimental as rrx
from mcap.reader import make_reader


def fail(msg):
    print(f"check_recordings: FAIL: {msg}")
    sys.exit(1)


def main():
    out, name = Path(sys.argv[1]), sys.argv[2]
    rrd, mcap_path, csv_path = out / f"{name}.rrd", out / f"{name}.mcap", out / f"{name}.csv"
    r = subprocess.run(["rerun", "rrd", "verify", str(rrd)], capture_output=True, text=True)
    if r.returncode != 0:
        fail(f"rerun rrd verify: {r.stdout}{r.stderr}")
    print(f"rerun rrd verify {rrd}: ok")

    rows = list(csv.DictReader(open(csv_path)))
    by_step = {int(row["step"]): row for row in rows}
    store = rrx.RrdReader(str(rrd)).stream().collect()
    for entity, column in [("/stress/axial", "stress_axial"), ("/process/relative_density", "relative_density")]:
        # one entity at a time: the tensor's Arrow union columns do not convert to pandas
        df = store.reader(index="step", contents=entity).to_pandas()
        col = f"{entity}:Scalars:scalars"
        if col not in df.columns:
            fail(f"{col} not in the recording ({list(df.columns)[:10]} ...)")
        checked = 0
        for step, value in zip(df["step"], df[col]):
            if value is None or len(value) == 0:
                continue
            expected = float(by_step[int(step)][column])
            got = float(value[0])
            if abs(got - expected) > 1e-9 * max(1.0, abs(expected)):
                fail(f"{entity} at step {step}: rerun {got} vs csv {expected}")
            checked += 1
        if checked != len(rows):
            fail(f"{entity}: {checked} values in the recording, {len(rows)} rows in the CSV")
        print(f"{entity}: {checked} values match the CSV")

    with open(mcap_path, "rb") as f:
        topics = {}
        for schema, channel, message in make_reader(f).iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
    for t in ["/process", "/particles", "/phase"]:
        if topics.get(t, 0) == 0:
            fail(f"no {t} messages in {mcap_path} ({topics})")
    print(f"mcap topics: {topics}")

    with tempfile.TemporaryDirectory() as tmp:
        converted = Path(tmp) / "converted.rrd"
        r = subprocess.run(["rerun", "mcap", "convert", str(mcap_path), "-o", str(converted)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            fail(f"rerun mcap convert: {r.stdout}{r.stderr}")
        store = rrx.RrdReader(str(converted)).stream().collect()
        schema = str(store.schema())
        if "Points3D" not in schema:
            fail(f"rerun mcap convert yields no Points3D:\n{schema[:2000]}")
        print("rerun mcap convert: Points3D found")
    print("check_recordings: ok")


if __name__ == "__main__":
    main()
