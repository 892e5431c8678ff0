"""Drive buttons: the twist a held button sends is the motion its click jogs, in both frames."""

from __future__ import annotations

import numpy as np
import pytest

from app import drive, jog
from server import protocol as proto
from sim.errors import OutOfRangeError
from sim.frames import capsule_frame
from sim.teleop import twist_to_world

HEADINGS = [
    np.array([0.0, 0.0, -1.0]),
    np.array([0.6, 0.0, -0.8]),
    np.array([0.0, 1.0, 0.0]) / 1.0,
    np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81]),
]
ALL = (*jog.POSITION_BUTTONS, *jog.HEADING_BUTTONS, *drive.PAD_BUTTONS)


def jog_direction_world(button: jog.JogButton, frame: proto.JogFrame, heading: np.ndarray):
    """The world direction a click on ``button`` jogs along (the jog's frame convention)."""
    d = np.asarray(button.delta(1.0))
    return capsule_frame(heading) @ d if frame is proto.JogFrame.CAPSULE else d


@pytest.mark.parametrize("frame", list(proto.JogFrame))
@pytest.mark.parametrize("button", ALL, ids=lambda b: b.label)
@pytest.mark.parametrize("k", range(len(HEADINGS)))
def test_a_held_button_drives_along_its_jog(
    button: jog.JogButton, frame: proto.JogFrame, k: int
) -> None:
    heading = HEADINGS[k]
    linear, angular = drive.twist_vectors(button, frame, 0.01, 0.5)
    v, omega = twist_to_world(frame, np.asarray(linear), np.asarray(angular), heading)
    expected = jog_direction_world(button, frame, heading)
    if button.kind is proto.JogKind.POSITION:
        np.testing.assert_allclose(v, 0.01 * expected, atol=1e-12)
        np.testing.assert_allclose(omega, 0.0, atol=1e-12)
    else:
        # The backend drops the part along the heading (roll): compare what moves the heading.
        expected = expected - (expected @ heading) * heading
        np.testing.assert_allclose(omega, 0.5 * expected, atol=1e-12)
        np.testing.assert_allclose(v, 0.0, atol=1e-12)


def test_the_pad_reads_as_the_camera_sees_it() -> None:
    """Pointing down (the home hover), forward is down, and pitching up tips the heading
    toward the camera's up; the directions come from the backend's driver axes."""
    heading = np.array([0.0, 0.0, -1.0])
    by = {b.label: b for b in drive.PAD_BUTTONS}
    fwd, _ = drive.twist_vectors(by["Forward"], drive.PAD_FRAME, 0.01, 0.5)
    assert fwd == (0.01, 0.0, 0.0)  # the twist's own (forward, right, up)
    _, pitch = drive.twist_vectors(by["Pitch up"], drive.PAD_FRAME, 0.01, 0.5)
    assert pitch == (0.0, 0.5, 0.0)
    _, yaw = drive.twist_vectors(by["Yaw right"], drive.PAD_FRAME, 0.01, 0.5)
    assert yaw == (0.0, 0.0, 0.5)
    v, _ = twist_to_world(drive.PAD_FRAME, np.asarray(fwd), np.zeros(3), heading)
    np.testing.assert_allclose(v, [0.0, 0.0, -0.01], atol=1e-12)


def test_every_pad_label_is_unique_and_not_a_jog_label() -> None:
    """The keyboard script finds the pad's buttons by their text."""
    pad = [b.label for b in drive.PAD_BUTTONS]
    assert len(set(pad)) == len(pad)
    assert not set(pad) & {b.label for b in proto.JOG_BUTTONS}


@pytest.mark.parametrize("choice", ["0", "150", "nan", "-5"])
def test_a_bad_speed_fraction_is_refused(choice: str) -> None:
    with pytest.raises(OutOfRangeError):
        drive.speed_fraction(choice)


def test_speed_fractions() -> None:
    assert [drive.speed_fraction(c) for c in drive.SPEED_PERCENT_CHOICES] == [0.1, 0.25, 0.5, 1.0]
