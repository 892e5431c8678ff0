"""The Foxglove layout in the repository: up to date, and naming only channels that exist."""

from __future__ import annotations

import json
import re

import msgspec

from server.foxglove_io.layout import LAYOUT_PATH, layout_json
from server.foxglove_io.records import Metrics
from server.foxglove_io.topics import TOPIC_METRICS, channel_schemas


def test_the_layout_file_is_the_generated_one() -> None:
    assert LAYOUT_PATH.read_text() == layout_json(), "run python -m server.foxglove_io.layout"


def test_the_layout_names_only_recorded_channels_and_fields() -> None:
    text = LAYOUT_PATH.read_text()
    data = json.loads(text)
    panels = re.findall(r'"panelType": "(\w+)"', text)
    assert sorted(panels) == ["Image", "Log", "Plot", "Plot", "ThreeDee"]
    topics = set(channel_schemas())
    named = set(re.findall(r'"(/[a-z_/]+?)(?:\.[a-z_]+)?"', text))
    assert named and named <= topics, named - topics
    fields = {f.name for f in msgspec.structs.fields(Metrics)}
    plotted = re.findall(re.escape(TOPIC_METRICS) + r"\.([a-z_]+)", text)
    assert {"w", "w_threshold", "tracking_error_m"} <= set(plotted) <= fields
    assert data["content"]["type"] == "split"
