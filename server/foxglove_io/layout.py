"""The Foxglove layout for magcap's channels, built with the SDK's layout types.

Frames come from ``/tf`` (the 3D panel reads every transform channel). ``python -m
server.foxglove_io.layout [--out FILE]`` writes it (default:
:data:`LAYOUT_PATH`, the file kept in the repository): the 3D panel (the organ, the arm's
frames, the capsule, the magnet, the field lines; fixed in world), the capsule camera, plots of
w with its threshold and of the tracking and heading errors, and the log of events.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

from server.foxglove_io.topics import (
    FRAME_WORLD,
    TOPIC_CAMERA_CALIBRATION,
    TOPIC_CAMERA_IMAGE,
    TOPIC_LOG,
    TOPIC_METRICS,
    TOPIC_SCENE,
)

LAYOUT_PATH = Path(__file__).resolve().parents[2] / "assets" / "foxglove-layout.json"


def layout() -> fl.Layout:
    """The layout: 3D and camera on the left, plots and the log on the right."""
    three_d = fl.ThreeDeePanel(
        title="capsule and magnet",
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME_WORLD,
            fixed_frame=FRAME_WORLD,
            topics={TOPIC_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        ),
    )
    camera = fl.ImagePanel(
        title="capsule camera",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic=TOPIC_CAMERA_IMAGE, calibration_topic=TOPIC_CAMERA_CALIBRATION
            )
        ),
    )
    w_plot = _metrics_plot(
        "w and its threshold",
        {"w": "w", "w_threshold": "threshold", "w_hold": "w at the target"},
    )
    error_plot = _metrics_plot(
        "tracking error [m], heading error [rad]",
        {
            "tracking_error_m": "position [m]",
            "heading_error_rad": "heading [rad]",
            "estimate_error_m": "estimate [m]",
        },
    )
    events = fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render=TOPIC_LOG))
    left = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(content=camera)],
    )
    right = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=w_plot),
            fl.SplitItem(content=error_plot),
            fl.SplitItem(content=events),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=3, content=left),
                fl.SplitItem(proportion=2, content=right),
            ],
        )
    )


def layout_json() -> str:
    """The layout as the file holds it (indented, one trailing newline)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


def _metrics_plot(title: str, series: dict[str, str]) -> fl.PlotPanel:
    """A plot of fields of the metrics topic (field name → label)."""
    paths = [fl.PlotSeries(value=f"{TOPIC_METRICS}.{k}", label=v) for k, v in series.items()]
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=paths))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m server.foxglove_io.layout")
    parser.add_argument("--out", type=Path, default=LAYOUT_PATH, help=f"({LAYOUT_PATH.name})")
    args = parser.parse_args(argv)
    args.out.write_text(layout_json())
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
