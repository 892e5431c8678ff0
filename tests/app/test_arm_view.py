"""The console draws the backend's arm: the state's arm from its URDF at the state's base, its
joints matched by name (a hand's fingers at zero); a user's URDF the console lacks is said."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest
import viser

from app.arm_view import ArmView
from app.scene import load_urdf
from sim.params import Params
from tests.server.test_protocol import example_state
from tests.server.test_zenoh_config import free_port

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


@pytest.fixture
def server():
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


def test_a_state_naming_the_panda_draws_it_at_its_base_with_seven_joints(
    server, params: Params
) -> None:
    view = ArmView(server, params, load_urdf)
    assert view.name == "ur5" and len(view.joint_names) == 6
    q = tuple(0.1 * (i + 1) for i in range(7))
    state = msgspec.structs.replace(
        example_state(), q=q, joint_names=PANDA_JOINTS, arm="panda", arm_base=(0.1, -0.2, 0.3)
    )
    view.update(state)
    assert view.name == "panda" and view.missing is None
    assert set(PANDA_JOINTS) <= set(view.joint_names)  # the URDF's fingers come too
    np.testing.assert_allclose(view.root.position, (0.1, -0.2, 0.3))
    cfg = dict(zip(view.joint_names, view.configuration(state), strict=True))
    assert [cfg[name] for name in PANDA_JOINTS] == pytest.approx(q)
    assert all(v == 0.0 for name, v in cfg.items() if name not in PANDA_JOINTS)


def test_an_arm_the_console_does_not_know_is_said_not_drawn(server, params: Params) -> None:
    view = ArmView(server, params, load_urdf)
    state = msgspec.structs.replace(example_state(), arm="my_kuka", arm_base=(0.0, 0.0, 0.0))
    view.update(state)
    assert view.missing is not None and "my_kuka" in view.missing
    view.update(msgspec.structs.replace(state, arm="ur5"))  # the backend restarted with a UR5
    assert view.missing is None and len(view.joint_names) == 6
