"""The Foxglove channels of a recording (and of the live view): topics, schemas, frame names.

Channels that carry a Zenoh message unchanged (its JSON, byte for byte) are named after its
Zenoh key with a leading slash (:func:`raw_topic`, :data:`RAW_TOPICS`): a replay publishes
each again on its key (:func:`zenoh_key`). The others carry
Foxglove's well-known messages (protobuf, with Foxglove's schema names) made from them, or the
recording's own JSON records (:mod:`server.foxglove_io.records`), each with a JSON schema.
"""

from __future__ import annotations

import json

import foxglove
import msgspec

from server import protocol as proto
from server.foxglove_io import records
from sim.arm import frame_tree


def raw_topic(key: str) -> str:
    """The topic of the channel that carries Zenoh key ``key``'s payloads unchanged."""
    return "/" + key


def zenoh_key(topic: str) -> str:
    """The Zenoh key of a raw topic (inverse of :func:`raw_topic`)."""
    return topic.removeprefix("/")


TOPIC_STATE = raw_topic(proto.KEY_STATE)
"""Every state sample, its JSON as published (JSON schema ``magcap.State``)."""
TOPIC_EVENTS = raw_topic(proto.KEY_EVENTS)
"""Every event (decision), its JSON as published (``magcap.Event``)."""
TOPIC_COVERAGE = raw_topic(proto.KEY_COVERAGE)
"""The camera node's coverage reports as published (``magcap.CoverageReport``)."""
TOPIC_CAMERA_INFO = raw_topic(proto.KEY_CAMERA)
"""Each camera frame's attachment (``magcap.CameraFrame``): the pose it was rendered from."""
RAW_TOPICS = (TOPIC_STATE, TOPIC_EVENTS, TOPIC_COVERAGE, TOPIC_CAMERA_INFO)
"""Topics whose messages are Zenoh payloads unchanged."""
REPLAYED_TOPICS = (TOPIC_STATE, TOPIC_EVENTS)
"""What ``--replay FILE.mcap`` publishes again (as the JSON-lines replay does)."""

TOPIC_JOINTS = "/joint_states"
"""``foxglove.JointStates``: the arm's joints of each state sample [rad]."""
TOPIC_TF = "/tf"
"""``foxglove.FrameTransforms``: world → base → each link → flange → magnet; world → capsule,
estimate, target (each state sample); capsule → camera (with each camera frame)."""
TOPIC_CAMERA_IMAGE = "/camera/image"
"""``foxglove.CompressedImage``: each capsule camera frame (JPEG), in frame :data:`FRAME_CAMERA`."""
TOPIC_CAMERA_CALIBRATION = "/camera/calibration"
"""``foxglove.CameraCalibration``: the fisheye's intrinsics (Kannala–Brandt, equidistant)."""
TOPIC_SCENE = "/scene"
"""``foxglove.SceneUpdate``: the stomach or tank, the capsule, the magnet, field lines, coverage."""
TOPIC_LOG = "/log"
"""``foxglove.Log``: every event (accepted: INFO; refused: WARNING)."""
TOPIC_METRICS = "/magcap/metrics"
"""JSON :class:`records.Metrics` of each state sample: w, threshold, errors, forces."""
TOPIC_COMMANDS = "/magcap/commands"
"""JSON :class:`records.ReceivedCommand`: every command received, its token left out."""

STATIC_TOPICS = (TOPIC_SCENE, TOPIC_CAMERA_CALIBRATION)
"""Topics with messages that hold until replaced (sent again to each new live subscriber)."""

FRAME_WORLD = frame_tree.FRAME_WORLD
FRAME_MAGNET = frame_tree.FRAME_MAGNET
FRAME_CAPSULE = "capsule"
FRAME_ESTIMATE = "capsule_estimate"
FRAME_TARGET = "target"
FRAME_CAMERA = "camera"

METADATA_NAME = "magcap"
"""Name of the MCAP metadata record with the run's version, scene, seed and settings."""


def json_schema(name: str, struct: type[msgspec.Struct]) -> foxglove.Schema:
    """A Foxglove JSON schema named ``name`` for the messages of ``struct`` (from msgspec)."""
    data = json.dumps(msgspec.json.schema(struct)).encode()
    return foxglove.Schema(name=name, encoding="jsonschema", data=data)


JSON_SCHEMAS: dict[str, tuple[str, type[msgspec.Struct]]] = {
    TOPIC_STATE: ("magcap.State", proto.State),
    TOPIC_EVENTS: ("magcap.Event", proto.Event),
    TOPIC_COVERAGE: ("magcap.CoverageReport", proto.CoverageReport),
    TOPIC_CAMERA_INFO: ("magcap.CameraFrame", proto.CameraFrame),
    TOPIC_METRICS: ("magcap.Metrics", records.Metrics),
    TOPIC_COMMANDS: ("magcap.ReceivedCommand", records.ReceivedCommand),
}
"""Each JSON channel's schema name and the struct it is generated from."""


def channel_schemas() -> dict[str, tuple[foxglove.Schema, str]]:
    """Every channel's schema and message encoding, by topic (one table for every output)."""
    from foxglove import messages as fm

    protobuf = {
        TOPIC_JOINTS: fm.JointStates,
        TOPIC_TF: fm.FrameTransforms,
        TOPIC_CAMERA_IMAGE: fm.CompressedImage,
        TOPIC_CAMERA_CALIBRATION: fm.CameraCalibration,
        TOPIC_SCENE: fm.SceneUpdate,
        TOPIC_LOG: fm.Log,
    }
    out = {topic: (cls.get_schema(), "protobuf") for topic, cls in protobuf.items()}
    for topic, (name, struct) in JSON_SCHEMAS.items():
        out[topic] = (json_schema(name, struct), "json")
    return out
