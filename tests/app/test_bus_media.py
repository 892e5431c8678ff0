"""``Bus(media=False)``: a node that only drives (the gamepad) never receives the camera stream,
while a console's bus on the same port does."""

from __future__ import annotations

from app.bus import Bus
from server import protocol as proto
from server.zenoh_config import client_config
from tests.app.fake_backend import FakeBackend
from tests.server.test_zenoh_config import free_port, wait_for


def test_media_false_skips_the_camera_and_keeps_state() -> None:
    port = free_port()
    frame = proto.CameraFrame(
        t=1.0, position=(0.0, 0.0, 0.1), orientation=(1.0, 0.0, 0.0, 0.0), fov_deg=156.0,
        width=8, height=8,
    )  # fmt: skip
    with FakeBackend(port) as backend:
        console = Bus(client_config(port), "console-media")
        driver = Bus(client_config(port), "driver-media", media=False)
        console.start()
        driver.start()
        try:
            wait_for(lambda: driver.state_count > 3 and console.state_count > 3, "state")
            publisher = backend.session.declare_publisher(proto.KEY_CAMERA)

            def sent() -> bool:
                publisher.put(b"\xff\xd8jpeg", attachment=proto.encode(frame))
                return console.camera_count > 3

            wait_for(sent, "frames at the console")
            assert driver.camera is None and driver.camera_count == 0
            assert driver.state is not None
        finally:
            driver.close()
            console.close()
