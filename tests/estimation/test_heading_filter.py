"""The heading filter: it predicts with the torque model, beats the sensor, handles latency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.errors import NonFiniteError, NotUnitVectorError, OutOfRangeError, ShapeError
from sim.estimation.heading_filter import HeadingFilter, HeadingFilterConfig, HeadingModel
from sim.estimation.localization import perturbed_heading
from sim.magnetics.dipole import dipole_field, equilibrium_distance
from sim.plant.capsule import CapsulePlant
from sim.plant.fields import DipoleField, MagnetState

SIGMA_RAD = math.radians(1.0)
RATE_HZ = 90.0


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, float(a @ b)))))


class TurningMagnet:
    """The real plant under a point-dipole magnet held above it whose dipole tilts in time."""

    def __init__(self, params, tilt_rate_rad_s: float = 0.0, torque_bias_nm=(0.0, 0.0, 0.0)):
        self.params = params
        m_a = params.actuator.dipole_moment_a_m2
        self.m_a = m_a
        self.plant = CapsulePlant(params, DipoleField(m_a))
        c = np.asarray(params.scene.tank_center_m, dtype=float)
        d = equilibrium_distance(
            m_a, params.capsule.dipole_moment_a_m2, params.capsule.apparent_weight_n
        )
        self.magnet_position = c + np.array([0.0, 0.0, d])
        self.rate = tilt_rate_rad_s
        self.plant.reset(position_m=c, heading=self.dipole(0.0))  # on the axis: along m̂_a
        self.plant.torque_bias_nm = torque_bias_nm

    def dipole(self, t: float) -> np.ndarray:
        a = self.rate * t  # tilt about world x from pointing straight down
        return np.array([0.0, math.sin(a), -math.cos(a)])

    def state(self, t: float) -> MagnetState:
        return MagnetState(self.magnet_position, self.dipole(t))

    def modelled_field(self, t: float) -> np.ndarray:
        """H of the point dipole at the capsule's true position [A/m]."""
        r = self.plant.position_m - self.magnet_position
        return dipole_field(r, self.m_a * self.dipole(t))

    def run(self, filt: HeadingFilter, seconds: float, rng, measure=lambda t: True):
        """Step the plant at 1 kHz, measure at 90 Hz when ``measure(t)``; per-sample errors."""
        dt = self.plant.dt_s
        every = round(1.0 / (RATE_HZ * dt))
        out = []  # (t, estimate error [°], measurement error [°] or nan)
        t0 = filt.t_s
        for k in range(1, round(seconds / dt) + 1):
            self.plant.step(self.state(t0 + (k - 1) * dt))
            if k % every:
                continue
            t = t0 + k * dt
            truth = self.plant.heading
            filt.predict_to(t, self.modelled_field(t))
            z_err = math.nan
            if measure(t):
                z = perturbed_heading(truth, SIGMA_RAD, rng.standard_normal(3))
                filt.update(z, SIGMA_RAD, t_measured_s=t)
                z_err = angle_deg(z, truth)
            out.append((t, angle_deg(filt.heading, truth), z_err))
        return np.array(out)


def test_estimate_beats_the_sensor_on_the_real_plant(params) -> None:
    rig = TurningMagnet(params, tilt_rate_rad_s=math.radians(4.0))
    model = HeadingModel.from_body(rig.plant.body)
    filt = HeadingFilter(rig.plant.heading, model)
    rows = rig.run(filt, 8.0, np.random.default_rng(1))
    settled = rows[rows[:, 0] > 1.0]
    est, raw = settled[:, 1].mean(), settled[:, 2].mean()
    print(f"heading estimate error {est:.3f}°, raw measurements {raw:.3f}° (σ 1° per axis)")
    # The raw angle error is Rayleigh distributed: mean σ √(π/2) ≈ 1.25°.
    # Seeds 0–19 (AMD EPYC): raw 1.21–1.28°, the estimate 0.55–0.62° and 0.45–0.50 of raw,
    # 0–1 rejected; each bound 2× the worst but est < σ (1.6×), the claim itself, left as is.
    assert 1.1 < raw < 1.4
    assert est < raw and est < math.degrees(SIGMA_RAD)
    assert filt.rejected_count <= 2


def test_the_torque_model_carries_the_estimate_through_a_measurement_gap(params) -> None:
    """While no measurement arrives, the field turns 10°; the model turns the estimate along."""
    rate = math.radians(40.0)
    rig = TurningMagnet(params, tilt_rate_rad_s=rate)
    filt = HeadingFilter(rig.plant.heading, HeadingModel.from_body(rig.plant.body))
    rng = np.random.default_rng(2)
    rig.run(filt, 2.0, rng)
    last_z = rig.plant.heading.copy()
    gap_start = filt.t_s
    rows = rig.run(filt, 0.25, rng, measure=lambda t: False)
    turned = angle_deg(rig.plant.heading, last_z)
    print(f"turned {turned:.1f}° in the gap; estimate error at its end {rows[-1, 1]:.2f}°")
    assert turned > 8.0  # a held measurement would be this far off
    # Seeds 0–19 (AMD EPYC): it turns 16.4° on each, the estimate ends 0.24–1.09° off; the
    # bound is 2× the worst.
    assert rows[-1, 1] < 2.2
    assert filt.time_since_update_s == pytest.approx(filt.t_s - gap_start, abs=0.02)


def test_field_offset_learns_a_torque_bias(params) -> None:
    """A constant torque tilts the capsule off the modelled field; the offset explains it."""
    rig = TurningMagnet(params, torque_bias_nm=(4e-6, 0.0, 0.0))
    filt = HeadingFilter(rig.plant.heading, HeadingModel.from_body(rig.plant.body))
    rng = np.random.default_rng(3)
    rows = rig.run(filt, 4.0, rng)
    # The last 2 s, sampled every 0.1 s: the offset is a random walk the filter re-estimates
    # from each 1° measurement, so one sample of it carries that noise; its mean does not.
    tilts, offsets = [], []
    for _ in range(20):
        rows = np.vstack([rows, rig.run(filt, 0.1, rng)])
        h_field = rig.modelled_field(filt.t_s)
        h_field /= np.linalg.norm(h_field)
        tilts.append(angle_deg(rig.plant.heading, h_field))
        offsets.append(math.degrees(float(np.linalg.norm(filt.field_offset_rad))))
    tilt, offset = float(np.mean(tilts)), float(np.mean(offsets))
    print(f"tilt off the modelled field {tilt:.2f}°, estimated offset {offset:.2f}° (2-s means)")
    assert tilt > 3.0
    # Seeds 0–19 (AMD EPYC): the tilt 13.17° on each; the 2-s means differ by 0.004–0.22° (the
    # last samples by 0.05–1.05°, which broke the 0.5° this asserted of them); the bound is 2×
    # the worst.
    assert abs(offset - tilt) < 0.45
    assert rows[rows[:, 0] > 3.0, 1].mean() < math.degrees(SIGMA_RAD)


def _static_filter(**config) -> HeadingFilter:
    model = HeadingModel(
        stiffness_per_field=1.0, drag_linear_s=2.0, boundary_layer_gain_s05=0.0, drag_quadratic=0.0
    )
    return HeadingFilter([0.0, 0.0, -1.0], model, config=HeadingFilterConfig(**config))


FIELD = np.array([0.0, 0.0, -900.0])  # ω_n = 30 rad/s along the heading


def test_delayed_measurements_match_on_time_fusion() -> None:
    rng = np.random.default_rng(4)
    truth = np.array([0.0, math.sin(0.03), -math.cos(0.03)])
    zs = [perturbed_heading(truth, SIGMA_RAD, rng.standard_normal(3)) for _ in range(60)]
    on_time, late = _static_filter(), _static_filter()
    lag = 4
    latency = lag / RATE_HZ  # on the filters' common step grid: fused exactly at its time
    for k in range(lag):  # the late filter runs ahead on the same grid
        late.predict_to((k + 1) / RATE_HZ, FIELD)
    for k, z in enumerate(zs):
        t = (k + 1) / RATE_HZ
        on_time.predict_to(t, FIELD)
        on_time.update(z, SIGMA_RAD, t_measured_s=t)
        late.predict_to((k + 1 + lag) / RATE_HZ, FIELD)
        result = late.update(z, SIGMA_RAD, t_measured_s=t)
        assert result.accepted and result.age_s == pytest.approx(latency)
        assert result.replayed_steps > 0
    for k in range(len(zs), len(zs) + lag):  # catch up on the same grid
        on_time.predict_to((k + 1) / RATE_HZ, FIELD)
    assert angle_deg(on_time.heading, late.heading) < 1e-6
    np.testing.assert_allclose(on_time.covariance, late.covariance, rtol=1e-9)
    # Older than the history: fused now, moved along the rate, counted.
    assert late.update(zs[-1], SIGMA_RAD, t_measured_s=late.t_s - 1.0).age_s == 1.0
    assert late.stale_count == 1


def test_outlier_is_gated_and_a_real_jump_recentres() -> None:
    filt = _static_filter()
    down = np.array([0.0, 0.0, -1.0])
    for k in range(90):
        filt.predict_to((k + 1) / RATE_HZ, FIELD)
        filt.update(down, SIGMA_RAD)
    side = np.array([0.0, math.sin(0.5), -math.cos(0.5)])  # 29° away
    result = filt.update(side, SIGMA_RAD)
    assert not result.accepted and result.innovation_rad == pytest.approx(0.5)
    assert angle_deg(filt.heading, down) < 0.1
    for _ in range(3):
        assert not filt.update(side, SIGMA_RAD).reinitialized
    assert filt.update(side, SIGMA_RAD).reinitialized
    assert angle_deg(filt.heading, side) < 1e-9 and filt.reinit_count == 1


def test_covariance_stays_symmetric_positive_definite_and_state_is_read_only() -> None:
    filt = _static_filter()
    rng = np.random.default_rng(5)
    for k in range(200):
        filt.predict_to((k + 1) / RATE_HZ, FIELD * (1.0 + 0.5 * math.sin(k / 10)))
        filt.update(perturbed_heading(filt.heading, SIGMA_RAD, rng.standard_normal(3)), SIGMA_RAD)
        P = filt.covariance
        assert np.allclose(P, P.T) and np.all(np.linalg.eigvalsh(P) > 0)
    assert abs(float(filt.heading @ filt.heading_rate_rad_s)) < 1e-12  # tangent
    assert abs(float(filt.heading @ filt.field_offset_rad)) < 1e-12
    with pytest.raises(ValueError):
        filt.heading[0] = 1.0


@pytest.mark.parametrize(
    ("call", "error", "argument"),
    [
        (lambda f: f.update([0.0, 0.0, 2.0]), NotUnitVectorError, "z"),
        (lambda f: f.update([0.0, 1.0]), ShapeError, "z"),
        (lambda f: f.update([0.0, 0.0, -1.0], 0.0), OutOfRangeError, "noise_std_rad"),
        (lambda f: f.update([0.0, 0.0, -1.0], t_measured_s=5.0), OutOfRangeError, "t_measured_s"),
        (lambda f: f.predict_to(-1.0, FIELD), OutOfRangeError, "t_s"),
        (lambda f: f.predict_to(math.nan, FIELD), NonFiniteError, "t_s"),
        (lambda f: f.predict_to(1.0, [0.0, math.inf, 0.0]), NonFiniteError, "field_a_m"),
        (lambda f: f.reset([1.0, 1.0, 1.0]), NotUnitVectorError, "heading"),
    ],
)
def test_bad_inputs_raise_typed_errors(call, error, argument) -> None:
    with pytest.raises(error) as info:
        call(_static_filter())
    assert info.value.argument == argument


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"accel_psd_rad2_s3": -1.0}, "accel_psd_rad2_s3"),
        ({"gate_chi2": 0.0}, "gate_chi2"),
        ({"reinit_after_rejections": -1}, "reinit_after_rejections"),
        ({"max_step_s": 0.0}, "max_step_s"),
        ({"initial_heading_std_rad": 0.0}, "initial_heading_std_rad"),
    ],
)
def test_bad_config_raises_typed_errors(kwargs, argument) -> None:
    with pytest.raises(OutOfRangeError) as info:
        HeadingFilterConfig(**kwargs)
    assert info.value.argument == argument
