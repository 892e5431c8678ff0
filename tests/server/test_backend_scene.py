"""``python -m server --scene stomach`` through the real backend: the capsule in the phantom."""

from __future__ import annotations

import numpy as np
import pytest

from server import protocol as proto
from sim.anatomy import default_stomach, default_stomach_sdf
from sim.params import load_params
from tests.server.harness import Client, backend, levitating

pytestmark = pytest.mark.timeout(240)
C = proto.RejectCode
DOWN = [0.0, 0.0, -1.0]


@pytest.fixture(scope="module")
def op(tmp_path_factory: pytest.TempPathFactory):
    with backend(tmp_path_factory.mktemp("stomach"), "--free-run", "--scene", "stomach") as proc:
        with Client(proc.port, "operator") as c:
            c.take_lease()
            c.wait_state(levitating, 60.0)
            yield c
            assert_inside_the_stomach([s for _, s in c.states])
        assert proc.alive(), proc.log()


def assert_inside_the_stomach(states: list[proto.State]) -> None:
    """Every published capsule position lies in the lumen, a capsule radius from the wall."""
    radius = load_params().capsule.diameter_m / 2
    positions = np.array([s.capsule_position for s in states])
    assert len(positions) > 10
    assert (default_stomach_sdf().distance_m(positions) <= -radius + 1e-6).all()


def test_state_says_stomach_and_the_capsule_hovers_at_home(op: Client) -> None:
    state = op.wait_state(levitating)
    assert state.scene is proto.Scene.STOMACH
    home = default_stomach().home_m
    assert state.target_position == pytest.approx(home.tolist(), abs=1e-9)
    assert np.linalg.norm(np.asarray(state.capsule_position) - home) < 0.003


def test_a_target_beyond_the_wall_is_refused_naming_the_landmark(op: Client) -> None:
    home = default_stomach().home_m
    above = (home + [0.0, 0.0, 0.09]).tolist()  # past the anterior wall, inside the tank's box
    reply = op.cmd("target", position=above, heading=DOWN)
    assert not reply.accepted and reply.code == C.OUT_OF_TANK
    assert "outside the stomach" in reply.reason and "mm beyond the wall of the" in reply.reason
    assert any(lm in reply.reason for lm in ("body", "antrum", "fundus", "cardia"))
    inside = (home + [0.0, 0.0, 0.01]).tolist()
    assert op.cmd("target", position=inside, heading=DOWN).accepted
    op.wait_state(lambda s: s.target_position == pytest.approx(inside, abs=1e-12))
    op.wait_state(levitating, 30.0)


def test_a_preset_that_does_not_fit_is_refused_and_one_that_fits_runs(op: Client) -> None:
    raster = op.cmd("preset", action="start", name="raster")
    assert not raster.accepted and raster.code == C.OUT_OF_TANK
    assert "of the preset" in raster.reason and "wall of the" in raster.reason
    assert op.latest().preset is None
    assert op.cmd("preset", action="start", name="heading").accepted
    op.wait_state(lambda s: s.preset == "heading" and s.preset_progress > 0.05)
    assert op.cmd("preset", action="stop").accepted
    op.wait_state(lambda s: s.preset is None)


def test_reset_sends_the_capsule_home_in_the_stomach(op: Client) -> None:
    home = default_stomach().home_m.tolist()
    assert op.jog("position", (0.004, 0.0, 0.0)).accepted
    op.wait_state(lambda s: s.target_position[0] > home[0] + 0.003)
    assert op.cmd("reset").accepted
    op.wait_state(lambda s: s.target_position == pytest.approx(home, abs=1e-9))
    op.wait_state(levitating, 30.0)
