"""Commands over the wire, real backend in --free-run: the gate, presets, e-stop, config."""

from __future__ import annotations

import math

import numpy as np
import pytest

from server import protocol as proto
from server.preset_factory import PRESET_NAMES
from sim.arm.model import ArmMagnet
from sim.gate import GateLimits
from sim.params import load_params
from tests.server.harness import Client, backend, levitating, wait_for

pytestmark = pytest.mark.timeout(180)
C = proto.RejectCode


@pytest.fixture(scope="module")
def op(tmp_path_factory: pytest.TempPathFactory):
    """The operator: holds the lease of a free-running backend, capsule levitating."""
    with backend(tmp_path_factory.mktemp("cmd"), "--free-run") as proc:
        with Client(proc.port, "operator") as c:
            c.take_lease()
            c.wait_state(levitating, 30.0)
            yield c
            assert_limits_kept([s for _, s in c.states])
        assert proc.alive(), proc.log()


def assert_limits_kept(states: list[proto.State]) -> None:
    """Joint limits and speeds, the magnet's distance and the tank held in every sample."""
    params = load_params()
    arm = ArmMagnet(params)
    lo, hi = np.asarray(params.scene.tank_min_m), np.asarray(params.scene.tank_max_m)
    min_distance = GateLimits().min_magnet_distance_m
    assert len(states) > 100
    # The distance is the gate's limit on commanded motion. An e-stop freezes the arm, and the
    # capsule, whose levitation is unstable without control, may drift toward the magnet; the
    # check resumes once the e-stop has cleared and the capsule is back beyond the distance.
    recovering = False
    for s in states:
        q = np.asarray(s.q)
        assert np.all(q >= arm.q_lower_rad) and np.all(q <= arm.q_upper_rad), s.q
        p = np.asarray(s.capsule_position)
        assert np.all(p >= lo - 1e-3) and np.all(p <= hi + 1e-3), p
        distance = np.linalg.norm(np.asarray(s.magnet_position) - p)
        recovering = s.estop or (recovering and distance < min_distance)
        if not recovering:
            assert distance >= min_distance, s
    ticks = {s.t: np.asarray(s.q) for s in states}  # republished samples share their q
    times = sorted(ticks)
    for a, b in zip(times, times[1:], strict=False):
        if b - a > 1e-6:
            speed = np.abs(ticks[b] - ticks[a]) / (b - a)
            assert np.all(speed <= arm.qd_max_rad_s * 1.01), (a, b, speed)


def angle_deg(a, b) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, float(np.dot(a, b))))))


def settle(c: Client, seconds: float = 2.0) -> proto.State:
    """Let the simulation run ``seconds`` of simulated time (free run: a fraction of that)."""
    return c.wait_sim_time(seconds)


def test_jogs_toward_the_wrist_singularity_are_refused_and_a_jog_back_accepted(op: Client) -> None:
    """Heading jogs of 10° about world +x from the hover tilt −z toward +y: w falls (≈ 39 at the
    hover, below 20 within 8 jogs; where heading is given up near the singularity the branch
    the arm takes keeps w above the default threshold of 2, so the test sets 20)."""
    assert op.cmd("config", w_threshold=20.0).accepted
    try:
        _jog_toward_the_singularity_and_back(op)
    finally:
        assert op.cmd("config", w_threshold=2.0).accepted
    # Home again for the other tests.
    go_home(op)


def _jog_toward_the_singularity_and_back(op: Client) -> None:
    step = (math.radians(10.0), 0.0, 0.0)
    replies = []
    for _ in range(12):
        reply = op.jog("heading", step)
        replies.append(reply)
        if not reply.accepted:
            break
        assert reply.w_now is not None and reply.w_predicted is not None
        settle(op, 3.0)
    refused = replies[-1]
    figures = [(r.w_now, r.w_predicted) for r in replies]
    assert not refused.accepted, figures
    assert refused.code == C.GATE, refused
    threshold = op.latest().w_threshold
    # Predicted against predicted: the way or the end below the threshold, the current
    # target's predicted w (the basis) above it.
    w_gate = min(refused.w_predicted, refused.w_along)
    assert w_gate < threshold <= refused.w_hold, refused
    assert "threshold" in refused.reason and f"{threshold:.2f}" in refused.reason
    assert f"{refused.w_hold:.2f}" in refused.reason and f"{w_gate:.2f}" in refused.reason
    assert len(replies) >= 4 and all(r.accepted for r in replies[:-1])
    assert all(min(r.w_predicted, r.w_along) >= threshold for r in replies[:-1])
    # Every decision was published on magcap/events too, with its figures.
    wait_for(
        lambda: any(
            e.seq == refused.seq and e.code == C.GATE and e.w_predicted == refused.w_predicted
            and e.client == "operator" and e.command == proto.CommandName.JOG
            for e in list(op.events)
        ),
        "the gate's event",
    )  # fmt: skip
    # The target did not move with the refused jog; the way back is open.
    back = op.jog("heading", tuple(-x for x in step))
    assert back.accepted, back
    assert back.w_predicted > back.w_hold and back.w_predicted >= threshold > w_gate


HOME = (0.45, 0.0, -0.20)


def go_home(c: Client) -> None:
    """Target the tank centre, pointing down, and wait until the capsule hovers there."""
    assert c.cmd("target", position=list(HOME), heading=[0.0, 0.0, -1.0]).accepted
    c.wait_state(lambda s: s.target_position == pytest.approx(HOME, abs=1e-12))
    c.wait_state(levitating, 30.0)


def reset_home(c: Client) -> None:
    """Reset, and wait until the capsule hovers at home on the gated way the reset planned.

    The way goes in legs when the capsule is far; a leg the gate refuses on the way ends the
    route where it is (an event says why), and the operator resets again from there, as here,
    up to three times.
    """
    assert c.cmd("reset").accepted
    c.wait_state(lambda s: not s.estop)
    for attempt in range(3):
        try:
            c.wait_state(lambda s: s.target_position == pytest.approx(HOME), 40.0)
            break
        except AssertionError:
            if attempt == 2:
                raise
            assert c.cmd("reset").accepted
    c.wait_state(levitating, 30.0)


def test_position_jog_moves_the_target_by_its_delta_in_world_and_capsule_frames(op: Client) -> None:
    before = op.latest().target_position
    reply = op.jog("position", (0.002, 0.0, 0.0))
    assert reply.accepted and reply.w_now > 0 and reply.w_predicted > 0
    after = op.wait_state(lambda s: s.target_position != before).target_position
    assert after == pytest.approx((before[0] + 0.002, before[1], before[2]), abs=1e-12)
    # Capsule frame: z along the heading (down), so +z moves the target down.
    reply = op.jog("position", (0.0, 0.0, 0.002), frame="capsule")
    assert reply.accepted
    lower = op.wait_state(lambda s: s.target_position != after).target_position
    assert lower[2] == pytest.approx(after[2] - 0.002, abs=1e-9)
    go_home(op)


@pytest.mark.parametrize(
    ("fields", "code"),
    [
        ({"kind": "position", "delta": [0.05, 0.0, 0.0]}, C.OVERSIZED),
        ({"kind": "heading", "delta": [0.0, 1.0, 0.0]}, C.OVERSIZED),
    ],
)
def test_oversized_jogs_are_refused(op: Client, fields: dict, code: proto.RejectCode) -> None:
    before = op.latest().target_position
    reply = op.cmd("jog", frame="world", **fields)
    assert not reply.accepted and reply.code == code and reply.reason
    assert op.latest().target_position == before


def test_the_default_scene_is_the_tank(op: Client) -> None:
    assert op.latest().scene is proto.Scene.TANK


def test_targets_outside_the_tank_are_refused(op: Client) -> None:
    reply = op.cmd("target", position=[0.45, 0.0, -0.30], heading=[0.0, 0.0, -1.0])
    assert not reply.accepted and reply.code == C.OUT_OF_TANK and "tank" in reply.reason
    assert reply.w_now is not None


def test_presets_start_pause_resume_stop(op: Client) -> None:
    unknown = op.cmd("preset", action="start", name="moonwalk")
    assert not unknown.accepted and unknown.code == C.UNKNOWN_PRESET
    assert "moonwalk" in unknown.reason and all(n in unknown.reason for n in PRESET_NAMES)
    assert op.cmd("preset", action="pause").code == C.NO_PRESET
    assert op.cmd("preset", action="start", name="raster").accepted
    running = op.wait_state(lambda s: s.preset == "raster" and s.preset_progress > 0.01)
    assert running.preset_state == proto.PresetState.RUNNING
    again = op.cmd("preset", action="start", name="heading")
    assert not again.accepted and again.code == C.PRESET_ACTIVE
    jog = op.jog("position", (0.0, 0.0, 0.001))
    assert not jog.accepted and jog.code == C.PRESET_ACTIVE and "raster" in jog.reason
    assert op.cmd("preset", action="pause").accepted
    paused = op.wait_state(lambda s: s.preset_state == proto.PresetState.PAUSED)
    later = settle(op, 1.0)
    assert later.preset_progress == pytest.approx(paused.preset_progress)
    assert op.cmd("preset", action="resume").accepted
    op.wait_state(lambda s: s.preset_progress > later.preset_progress + 0.005)
    assert op.cmd("preset", action="stop").accepted
    idle = op.wait_state(lambda s: s.preset is None)
    assert idle.preset_state == proto.PresetState.IDLE
    assert op.cmd("preset", action="stop").accepted  # stopping nothing is fine
    go_home(op)


def test_a_finished_preset_stops_itself_and_jogs_work_again(op: Client) -> None:
    assert op.cmd("preset", action="start", name="heading").accepted
    op.wait_state(lambda s: s.preset == "heading")
    op.wait_state(lambda s: s.preset is None, 60.0)
    op.wait_state(levitating, 30.0)
    before = op.latest().target_position
    up = op.jog("position", (0.0, 0.0, 0.001))
    assert up.accepted, up
    op.wait_state(lambda s: s.target_position[2] == pytest.approx(before[2] + 0.001, abs=1e-9))
    # The preset ends tilted near the wrist's singularity: a straight target home may be
    # refused there (the way dips under the threshold), so the test goes home as an operator
    # would, on reset's gated way.
    reset_home(op)


def test_estop_freezes_the_arm_until_reset(op: Client) -> None:
    assert op.jog("position", (0.003, 0.0, 0.0)).accepted  # off home, so reset has to go back
    op.wait_state(lambda s: s.target_position[0] > HOME[0] + 0.002)
    # Any client may press the e-stop, even one without the lease.
    bystander_reply = op.ask("estop", {"client": "bystander", "seq": 77})
    assert bystander_reply.accepted and bystander_reply.seq == 77
    frozen = op.wait_state(lambda s: s.estop)
    later = settle(op, 1.0)
    assert later.q == frozen.q  # the arm holds still
    jog = op.jog("position", (0.0, 0.0, 0.001))
    assert not jog.accepted and jog.code == C.ESTOP_ACTIVE
    start = op.cmd("preset", action="start", name="raster")
    assert not start.accepted and start.code == C.ESTOP_ACTIVE
    # Reset: only the holder; the e-stop clears and the capsule goes home.
    other = op.ask("reset", {"client": "bystander", "seq": 78})
    assert not other.accepted and other.code == C.NOT_LEASE_HOLDER
    reset_home(op)
    assert op.jog("position", (0.0, 0.0, 0.0)).accepted


def test_config_changes_show_in_state_and_bad_values_are_refused(op: Client) -> None:
    assert op.cmd("config", w_threshold=3.5).accepted
    op.wait_state(lambda s: s.w_threshold == 3.5)
    assert op.cmd("config", localization_hz=60.0, noise_std_m=0.0002).accepted
    s = op.wait_state(lambda s: s.localization.rate_hz == 60.0)
    assert s.localization.noise_std_m == 0.0002
    assert op.cmd("config", weights=[1, 1, 1, 2, 1, 1], r=0.9).accepted
    s = op.wait_state(lambda s: s.weights == (1, 1, 1, 2, 1, 1))
    assert s.r == 0.9
    assert s.heading_damping == 0.3  # the controller's default
    assert op.cmd("config", heading_damping=0.0).accepted  # the paper's exact step
    op.wait_state(lambda s: s.heading_damping == 0.0)
    negative = op.cmd("config", heading_damping=-0.1)
    assert not negative.accepted and "heading_damping" in negative.reason
    assert op.cmd("config", field_model="dipole").accepted
    op.wait_state(lambda s: s.field_model == proto.FieldModel.DIPOLE)
    s = op.latest()
    assert not s.localization.heading_sensing
    assert s.localization.heading_noise_std_rad == pytest.approx(math.radians(1.0))
    assert op.cmd("config", heading_sensing=True, heading_noise_std_rad=0.01).accepted
    s = op.wait_state(lambda s: s.localization.heading_sensing)
    assert s.localization.heading_noise_std_rad == 0.01
    s = settle(op, 2.0)  # the filter converges on the measured heading
    assert angle_deg(s.capsule_heading_estimate, s.capsule_heading) < 1.5
    big = op.cmd("config", heading_noise_std_rad=1.0)
    assert not big.accepted and big.code == C.OUT_OF_RANGE and "heading_noise_std_rad" in big.reason
    assert op.cmd("config", heading_sensing=False).accepted
    op.wait_state(lambda s: not s.localization.heading_sensing)
    bad = op.cmd("config", localization_hz=5000.0)
    assert not bad.accepted and bad.code == C.OUT_OF_RANGE and "[1, 500] Hz" in bad.reason
    unknown = op.cmd("config", gain=3.0)
    assert not unknown.accepted and unknown.code == C.MALFORMED and "gain" in unknown.reason
    nothing = op.cmd("config")
    assert not nothing.accepted and nothing.code == C.MALFORMED
    assert op.latest().localization.rate_hz == 60.0  # the refused change changed nothing
    assert op.cmd(
        "config", w_threshold=2.0, localization_hz=90.0, noise_std_m=0.0005,
        weights=[1] * 6, r=math.radians(60.0), field_model="distorted", heading_damping=0.3,
    ).accepted  # fmt: skip
    settle(op, 3.0)
    op.wait_state(levitating, 30.0)


def test_the_threshold_stays_between_its_floor_and_ceiling(op: Client) -> None:
    """No client can switch the gate off (that takes --allow-gate-off on the backend), nor
    set it above the home pose's w with its margin (reset always has a gated way home)."""
    s = op.latest()
    assert s.w_threshold_min == 1.0 and s.w_threshold_max is not None
    assert s.w_threshold_max < s.w_hold * 1.5  # of the order of the hover's w
    off = op.cmd("config", w_threshold=0.0)
    assert not off.accepted and off.code == C.OUT_OF_RANGE and "--allow-gate-off" in off.reason
    low = op.cmd("config", w_threshold=0.5)
    assert not low.accepted and "--w-threshold-min" in low.reason
    high = op.cmd("config", w_threshold=s.w_threshold_max * 1.01)
    assert not high.accepted and high.code == C.OUT_OF_RANGE and "home" in high.reason
    assert op.latest().w_threshold == s.w_threshold
    assert op.cmd("config", w_threshold=s.w_threshold_max).accepted
    assert op.cmd("config", w_threshold=s.w_threshold).accepted


def test_a_preset_that_would_cross_the_threshold_is_refused_at_start(op: Client) -> None:
    """The heading preset turns the capsule horizontal, where w falls far: at 0.8 x the
    hover's w it is refused before it starts, with the time, position and w of its first
    offending point; at the default threshold it runs."""
    go_home(op)
    s = settle(op, 10.0)  # the current target's predicted way has ended: the basis is home
    assert op.cmd("config", w_threshold=0.8 * s.w_hold).accepted
    try:
        refused = op.cmd("preset", action="start", name="heading")
        assert not refused.accepted and refused.code == C.GATE, refused
        t = float(refused.reason.split("t = ")[1].split(" s")[0])
        assert 0.0 < t < 20.0, refused.reason
        assert "position [" in refused.reason and ", w " in refused.reason
        assert op.latest().preset is None
    finally:
        assert op.cmd("config", w_threshold=s.w_threshold).accepted
    started = op.cmd("preset", action="start", name="singular-levitate")
    assert started.accepted, started  # the singular presets keep force control
    assert op.cmd("preset", action="stop").accepted
    go_home(op)


@pytest.mark.realtime  # the backend must run at 5 × real time: not beside other workers
def test_localization_loss_holds_the_arm_and_refuses_motion(tmp_path) -> None:
    """A scheduled outage (sim seconds 20 to 26): state says lost, the arm holds, then resumes."""
    args = ("--speed", "5", "--outage", "20:26")  # 4 s after the start, lost for > 1 s of wall
    with backend(tmp_path, *args) as proc, Client(proc.port, "op") as c:
        c.take_lease()
        lost = c.wait_state(lambda s: s.localization.status == proto.LocalizationStatus.LOST)
        reply = c.jog("position", (0.0, 0.0, 0.001))  # within ms: still lost for a second
        assert not reply.accepted and reply.code == C.LOCALIZATION_LOST, reply
        held = [s.q for _, s in c.states if s.localization.status == "lost" and s.t >= lost.t]
        assert len(set(held)) == 1  # not one joint moved while lost
        back = c.wait_state(lambda s: s.localization.status == proto.LocalizationStatus.OK)
        # Measurements return at 26 s; the first state seen says so within a state period of
        # the recovery, later only when a loaded machine makes the 5× loop publish sparsely.
        assert 26.0 <= back.t < 28.0
        assert c.jog("position", (0.0, 0.0, 0.0)).accepted


def test_heading_sensing_from_the_command_line(tmp_path) -> None:
    """``--heading-sensing``: state says so and the estimate is the filter's, not eq. (7)."""
    args = ("--free-run", "--heading-sensing", "--heading-noise-std-rad", "0.02")
    with backend(tmp_path, *args) as proc, Client(proc.port, "watcher", token=False) as c:
        s = c.wait_state(levitating, 30.0)
        assert s.localization.heading_sensing and s.localization.heading_noise_std_rad == 0.02
        s = settle(c, 3.0)
        errors = [
            angle_deg(x.capsule_heading_estimate, x.capsule_heading)
            for _, x in list(c.states)[-200:]
            if x.t >= s.t - 2.0
        ]
        assert errors and np.mean(errors) < 1.5
