"""The Foxglove layout of the live view (config/foxglove/rsb.json), built with foxglove-sdk's typed layouts.

A 3D view in the map frame (the lead's scene, the scan, true poses, the lead's fixes and plan, the limiting
barrel), the lead's state as a text panel, and each barrel's distance to its planned path over time.
`python -m rsbtools.layout [--barrels N]` rewrites the shipped file; tests/test_live_layout.py checks it is current.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import foxglove.layouts as fl

from rsb_common import topics

from . import paths

LAYOUT_FILE = paths.REPO / "config" / "foxglove" / "rsb.json"
DEFAULT_BARRELS = 5          # the plot's series: barrels 1..5 (scenarios/default.yaml); add more in the app


def layout(barrels: int = DEFAULT_BARRELS) -> fl.Layout:
    markers = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    scene = fl.ThreeDeePanel(title="road, scan, barrels and plan (map frame)", config=fl.ThreeDeeConfig(
        follow_tf=topics.MAP_FRAME, fixed_frame=topics.MAP_FRAME, follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=40.0, target=(12.0, -1.0, 0.0)),
        layers={"grid": fl.BaseRendererGridLayerSettings(visible=True, frame_id=topics.MAP_FRAME, size=60.0,
                                                         divisions=60)},
        topics={
            topics.LEAD_SCENE: markers,
            topics.MARKERS: markers,
            topics.LEAD_MARKERS: markers,
            topics.SCAN: fl.BaseRendererLaserScanTopicSettings(visible=True, point_size=4.0, color_mode="flat",
                                                              flat_color="#ff3030"),
            topics.GROUND_TRUTH: fl.BaseRendererPosesTopicSettings(visible=True, type="arrow"),
            topics.LEAD_FIXES: fl.BaseRendererPosesTopicSettings(visible=True, type="axis", axis_scale=0.5),
        }))
    state = fl.RawMessagesPanel(title="lead state: phase, limiting barrel, per-barrel status",
                                config=fl.RawMessagesConfig(topic_path=topics.LEAD_STATE, expansion="all"))
    plot = fl.PlotPanel(title="distance to the planned path (m)", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{topics.LEAD_STATE}.barrels[:]{{barrel_id=={i}}}.deviation", label=f"barrel {i}",
                             timestamp_method="headerStamp") for i in range(1, barrels + 1)],
        show_legend=True, min_y_value=0.0, y_axis_label="distance to path (m)", x_axis_label="time (s)"))
    right = fl.SplitContainer(direction="column", items=[fl.SplitItem(proportion=3, content=state),
                                                         fl.SplitItem(proportion=2, content=plot)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[fl.SplitItem(proportion=3, content=scene),
                                                                       fl.SplitItem(proportion=2, content=right)]))


def layout_json(barrels: int = DEFAULT_BARRELS) -> str:
    return json.dumps(json.loads(layout(barrels).to_json()), indent=1) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rsbtools.layout", description=__doc__.splitlines()[0])
    ap.add_argument("--barrels", type=int, default=DEFAULT_BARRELS)
    ap.add_argument("-o", "--output", type=Path, default=LAYOUT_FILE)
    args = ap.parse_args(argv)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(layout_json(args.barrels))
    print(f"layout written to {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
