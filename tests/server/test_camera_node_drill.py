"""The camera node paints the numbers drill's markers on the wall while the drill is in state
(the seed's markers, as the backend's drill places them), draws the compass drill's current
point as a beacon in the tank, and stops when the drill is gone."""

from __future__ import annotations

import time

import msgspec
import numpy as np
import zenoh

from server import protocol as proto
from server.camera_node import CameraNode
from server.zenoh_config import backend_config, client_config
from sim.camera import decode_jpeg
from sim.camera.scenes import camera_scene
from sim.frames import quaternion_z_to
from sim.params import load_params
from sim.scene import Scene
from sim.training.drills import DrillName, make_drill
from tests.server.harness import free_port, wait_for
from tests.server.test_protocol import example_state


class NodeUnderTest:
    """A camera node on ``scene`` fed states by a publisher of the test's own; each
    :meth:`show` renders one and returns the decoded frame."""

    def __init__(self, scene: Scene, params) -> None:
        port = free_port()
        self.source = zenoh.open(backend_config(port))
        self.node_session = zenoh.open(client_config(port))
        offset = 0.5 * params.capsule.length_m
        self.node = CameraNode(camera_scene(scene, params), self.node_session, offset,
                               scene_name=scene)  # fmt: skip
        self.frames: list[bytes] = []
        self.sub = self.source.declare_subscriber(
            proto.KEY_CAMERA_NODE_CAMERA, lambda s: self.frames.append(s.payload.to_bytes())
        )
        self.pub = self.source.declare_publisher(proto.KEY_STATE)
        time.sleep(0.5)  # the sessions have met

    def show(self, seq: int, centre: np.ndarray, looking: tuple, drill_status) -> np.ndarray:
        state = msgspec.structs.replace(
            example_state(seq), t=float(seq), capsule_position=proto.vec3(centre),
            capsule_orientation=looking, drill=drill_status,
        )  # fmt: skip
        self.pub.put(proto.encode(state))
        node = self.node
        wait_for(lambda: node._latest is not None and node._latest.seq == seq, "the state", 5.0)
        n = len(self.frames)
        assert node.step(report=False)
        wait_for(lambda: len(self.frames) > n, "the frame", 5.0)
        return decode_jpeg(self.frames[-1]).astype(int)

    def close(self) -> None:
        self.sub.undeclare()
        self.node.close()
        self.node_session.close()
        self.source.close()


CENTRE_PX = (slice(70, 90), slice(70, 90))


def test_the_numbers_drills_markers_are_in_the_camera_image() -> None:
    params = load_params()
    drill = make_drill(DrillName.NUMBERS, 0, params, np.zeros(3))
    first = drill.markers[0]
    offset = 0.5 * params.capsule.length_m
    centre = first.position_m + (0.025 + offset) * first.normal  # its square view
    looking = tuple(float(x) for x in quaternion_z_to(-first.normal))
    status = proto.DrillStatus(
        name=DrillName.NUMBERS, trainee="t", seed=0, elapsed_s=1.0, limit_s=240.0, found=0,
        total=8, target_position=proto.vec3(first.position_m), done=False, passed=None,
    )  # fmt: skip
    t = NodeUnderTest(Scene.STOMACH, params)
    try:
        marked = t.show(1, centre, looking, status)
        assert len(t.node.renderer.decals) == 8
        plain = t.show(2, centre, looking, None)
        assert t.node.renderer.decals == ()
        diff = np.abs(marked[CENTRE_PX] - plain[CENTRE_PX]).sum(axis=-1)
        assert (diff > 60).mean() > 0.3, "marker 1 fills the image's centre"
        ink = marked[CENTRE_PX].sum(axis=-1).min()
        assert ink < plain[CENTRE_PX].sum(axis=-1).min() - 150, "the number's dark strokes"
    finally:
        t.close()


def test_the_compass_drills_point_is_a_beacon_in_the_tank_camera() -> None:
    """The capsule at the start looking north: the point 75 mm away is a green disc at the
    image's centre; once the drill is done (no target) it is gone."""
    params = load_params()
    start = np.array([0.45, 0.0, -0.20])
    north = start + np.array([0.0, 0.075, 0.0])
    looking = tuple(float(x) for x in quaternion_z_to(np.array([0.0, 1.0, 0.0])))
    status = proto.DrillStatus(
        name=DrillName.COMPASS, trainee="t", seed=0, elapsed_s=1.0, limit_s=60.0, found=0,
        total=4, target_position=proto.vec3(north), done=False, passed=None, target_label="N",
    )  # fmt: skip
    t = NodeUnderTest(Scene.TANK, params)
    try:
        shown = t.show(1, start, looking, status)
        (beacon,) = t.node.renderer.beacons
        assert beacon.radius_m == 0.005
        done = msgspec.structs.replace(status, target_position=None, done=True, passed=True)
        plain = t.show(2, start, looking, done)
        assert t.node.renderer.beacons == ()
        # 5 mm at 63 mm from the lens: about 4.5° across, a disc of some 5 px radius.
        centre, around = shown[75:85, 75:85], plain[CENTRE_PX]
        green = (centre[..., 1] > centre[..., 0] + 40) & (centre[..., 1] > centre[..., 2] + 40)
        assert green.mean() > 0.3, "the point at the image's centre, green"
        assert not ((around[..., 1] > around[..., 0] + 40).any()), "the tank is not green"
    finally:
        t.close()
