"""The panel's pure helpers: heading angles, refusal texts."""

from __future__ import annotations

import pytest

from app.panel import Refusal, heading_angles_deg


def test_heading_angles() -> None:
    assert heading_angles_deg((0.0, 0.0, -1.0))[0] == pytest.approx(-90.0)
    elevation, azimuth = heading_angles_deg((0.0, 1.0, 0.0))
    assert elevation == pytest.approx(0.0) and azimuth == pytest.approx(90.0)


def test_refusal_w_text() -> None:
    assert Refusal(0.0, "a", "jog +Z", "gate", 0.83, 0.41).w_text() == "w now 0.83 → predicted 0.41"
    assert Refusal(0.0, "a", "reset", "not holder").w_text() == ""


def test_joint_labels_follow_the_arm() -> None:
    import msgspec

    from app.panel import UR_JOINT_LABELS, joint_labels
    from tests.server.test_protocol import example_state

    ur5 = example_state()
    assert joint_labels(ur5) == UR_JOINT_LABELS
    names = tuple(f"panda_joint{i}" for i in range(1, 8))
    panda = msgspec.structs.replace(ur5, q=(0.0,) * 7, joint_names=names, arm="panda")
    assert joint_labels(panda) == names
    unnamed = msgspec.structs.replace(panda, joint_names=())
    assert joint_labels(unnamed) == tuple(f"joint {i}" for i in range(1, 8))


def test_the_weights_field_reads_any_number_of_joints() -> None:
    from app.panel import format_weights, parse_weights

    assert parse_weights("1, 2.5 3,0.25") == (1.0, 2.5, 3.0, 0.25)
    assert parse_weights(format_weights((1.0,) * 7)) == (1.0,) * 7
    assert format_weights((0.123456, 2.0)) == "0.1235, 2"
    for bad in ("", "1, x", "1, nan", "inf"):
        assert parse_weights(bad) is None, bad
