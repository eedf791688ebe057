#!/usr/bin/env python3
"""Write sinterdem.rbl, the Rerun blueprint a recording opens ready with.

usage: python3 scripts/rerun_blueprint.py [OUT.rbl]      (default: sinterdem.rbl at the root)

Needs the Python SDK of the pinned version: pip install "rerun-sdk==0.36.3". Every sinterdem
recording has the application id "sinterdem", so the one file serves every run:

    rerun recordings/NAME.rrd sinterdem.rbl

The layout: the specimen's 3D view on the left, two thirds of the width; on the right the
stresses (axial, radial, principal, against the applied pressure, Pa), the relative density,
temperature, and the phase log; the time panel on the process-time timeline, following the
recording to its end (the whole run in the plots, the last snapshot in the 3D view).
"""
import sys
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

APPLICATION = "sinterdem"


def whole_run():
    """The time axis over the whole run, whatever the time cursor."""
    return rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                 end=rrb.TimeRangeBoundary.infinite()))


def blueprint() -> rrb.Blueprint:
    stresses = rrb.TimeSeriesView(
        name="stresses [Pa] (tension positive) and applied pressure",
        origin="/",
        contents=["/stress/axial", "/stress/radial", "/stress/principal/**", "/process/pressure",
                  "/process/punch_stress"],
        axis_x=whole_run(),
    )
    density = rrb.TimeSeriesView(name="relative density", origin="/process/relative_density",
                                 axis_x=whole_run())
    profile = rrb.TimeSeriesView(name="temperature [K]", origin="/process/temperature",
                                 axis_x=whole_run())
    # the recorder draws the specimen in µm (a static scale on `specimen`): the eye some
    # three die diameters away, looking at the middle of the compact
    specimen = rrb.Spatial3DView(
        name="specimen", origin="/", contents="/specimen/**", line_grid=False,
        eye_controls=rrb.EyeControls3D(kind="Orbital", position=[420.0, -420.0, 300.0],
                                       look_target=[0.0, 0.0, 80.0], eye_up=[0.0, 0.0, 1.0]),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            specimen,
            rrb.Vertical(
                stresses,
                density,
                profile,
                rrb.TextLogView(name="phases", origin="/phase"),
                row_shares=[3, 2, 2, 1],
            ),
            column_shares=[2, 1],
        ),
        rrb.TimePanel(timeline="process_time", state="expanded", play_state="following"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "sinterdem.rbl"
    blueprint().save(APPLICATION, out)
    print(f"wrote {out} (rerun-sdk {rr.__version__})")


if __name__ == "__main__":
    main()
