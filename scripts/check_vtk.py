#!/usr/bin/env python3
"""Checks a ParaView series with VTK's own reader (the `vtk` package; run by .ci/run).

usage: check_vtk.py DIR NAME

- DIR/NAME.pvd lists one .vtu per particle snapshot, as many as the MCAP's /particles messages;
- every .vtu reads with vtkXMLUnstructuredGridReader, with one point per particle and the arrays
  radius, velocity, angular_velocity, stress (9 components), mean_stress, material, contacts;
- the radii and mean stresses of each snapshot match the MCAP point cloud's (float32) values.
"""
import struct
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import vtk
from vtk.util.numpy_support import vtk_to_numpy
from mcap.reader import make_reader


def fail(msg):
    print(f"check_vtk: FAIL: {msg}")
    sys.exit(1)


def clouds(path):
    """The MCAP's /particles messages as (width, rows of x, y, z, radius, mean_stress, material)."""
    out = []
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=["/particles"]):
            d = message.data
            width = struct.unpack_from("<I", d, 32)[0]
            # the point data (24 bytes a point: 5 float32 and the uint32 material id) ends the
            # message but for is_dense (one byte), after its CDR sequence length
            at = len(d) - 1 - 24 * width
            if struct.unpack_from("<I", d, at - 4)[0] != 24 * width:
                fail("cannot find the point data of a /particles message")
            blob = d[at: at + 24 * width]
            rows = [struct.unpack_from("<5fI", blob, 24 * k) for k in range(width)]
            out.append((width, rows))
    return out


def main():
    out, name = Path(sys.argv[1]), sys.argv[2]
    pvd = ET.parse(out / f"{name}.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    snaps = clouds(out / f"{name}.mcap")
    if len(files) != len(snaps) or not files:
        fail(f"{len(files)} .vtu files in the series, {len(snaps)} snapshots in the MCAP")
    arrays = ["radius", "velocity", "angular_velocity", "stress", "mean_stress", "material", "contacts"]
    for f, (width, rows) in zip(files, snaps):
        r = vtk.vtkXMLUnstructuredGridReader()
        r.SetFileName(str(out / f))
        r.Update()
        grid = r.GetOutput()
        if grid.GetNumberOfPoints() != width:
            fail(f"{f}: {grid.GetNumberOfPoints()} points, the MCAP snapshot has {width}")
        pd = grid.GetPointData()
        for a in arrays:
            if pd.GetArray(a) is None:
                fail(f"{f}: no point array {a}")
        if pd.GetArray("stress").GetNumberOfComponents() != 9:
            fail(f"{f}: the stress has {pd.GetArray('stress').GetNumberOfComponents()} components")
        radius = vtk_to_numpy(pd.GetArray("radius"))
        mean = vtk_to_numpy(pd.GetArray("mean_stress"))
        material = vtk_to_numpy(pd.GetArray("material"))
        for k, row in enumerate(rows):
            if material[k] != row[5]:
                fail(f"{f}: particle {k} material {material[k]} against the MCAP's {row[5]}")
            if abs(radius[k] - row[3]) > 1e-6 * abs(row[3]):
                fail(f"{f}: particle {k} radius {radius[k]} against the MCAP's {row[3]}")
            if abs(mean[k] - row[4]) > 1e-6 * max(abs(row[4]), 1.0):
                fail(f"{f}: particle {k} mean stress {mean[k]} against the MCAP's {row[4]}")
    print(f"check_vtk: ok ({len(files)} snapshots of {snaps[0][0]} particles)")


if __name__ == "__main__":
    main()
