"""Reading an MCAP recording back as an outside program would: the ``mcap`` reader, Foxglove's
protobuf decoders (built from the schemas the file carries) and JSON for JSON channels."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


@dataclass
class Recording:
    schemas: dict[str, str]
    """Schema name by topic."""
    encodings: dict[str, str]
    """Message encoding by topic."""
    messages: dict[str, list[tuple[int, Any, bytes]]]
    """By topic: (log time [ns], decoded message, raw bytes), in log order."""
    metadata: dict[str, dict[str, str]]


def read(path: Path) -> Recording:
    protobuf = DecoderFactory()
    schemas: dict[str, str] = {}
    encodings: dict[str, str] = {}
    messages: dict[str, list] = defaultdict(list)
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[protobuf])
        summary = reader.get_summary()
        assert summary is not None, "a closed recording has a summary"
        for channel in summary.channels.values():
            schemas[channel.topic] = summary.schemas[channel.schema_id].name
            encodings[channel.topic] = channel.message_encoding
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                value = protobuf.decoder_for(channel.message_encoding, schema)(message.data)
            messages[channel.topic].append((message.log_time, value, message.data))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return Recording(schemas, encodings, dict(messages), metadata)


def protobuf_class(name: str, file_descriptor_set: bytes):
    """The message class of a protobuf schema (a serialized FileDescriptorSet, as MCAP and
    Foxglove's WebSocket protocol carry it)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def decode_foxglove(message) -> object:
    """A Foxglove SDK message object decoded back through its own schema."""
    schema = message.get_schema()
    return protobuf_class(schema.name, schema.data).FromString(message.encode())


def _quat_rotation(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def world_pose(transforms, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """``frame``'s position and rotation in world, composed along the transforms' tree."""
    by_child = {t.child_frame_id: t for t in transforms}
    chain = []
    while frame != "world":
        t = by_child[frame]
        chain.append(t)
        frame = t.parent_frame_id
    pos, rot = np.zeros(3), np.eye(3)
    for t in reversed(chain):
        tr = np.array([t.translation.x, t.translation.y, t.translation.z])
        pos, rot = pos + rot @ tr, rot @ _quat_rotation(t.rotation)
    return pos, rot
