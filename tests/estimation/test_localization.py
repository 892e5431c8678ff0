"""The simulated localization system: rates, noise, latency, dropouts, outages, reconfiguration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.errors import (
    InvalidInputError,
    NonFiniteError,
    NotUnitVectorError,
    OutOfRangeError,
    ShapeError,
)
from sim.estimation.localization import (
    HEADING_NOISE_STD_RAD,
    PAPER_RATES_HZ,
    Measurement,
    PositionSensor,
    SensorConfig,
)

PLANT_DT_S = 1e-3


def run_plant(
    sensor: PositionSensor, seconds: float, t0_s: float = 0.0, position=(0.0, 0.0, -0.22)
) -> list[tuple[float, Measurement]]:
    """Drive the sensor at 1 kHz for ``seconds``; return (plant time of delivery, measurement)."""
    p = np.asarray(position, dtype=float)
    out = []
    n0 = round(t0_s / PLANT_DT_S)
    for i in range(n0, n0 + round(seconds / PLANT_DT_S)):
        t = i * PLANT_DT_S
        sensor.sample(t, p)
        out.extend((t, m) for m in sensor.deliver(t))
    return out


@pytest.mark.parametrize("rate_hz", PAPER_RATES_HZ)
def test_samples_per_second_at_each_rate(rate_hz: float) -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=rate_hz), seed=1)
    got = run_plant(sensor, 10.0)
    assert len(got) == round(10 * rate_hz)
    t = np.array([m.t_measured_s for _, m in got])
    per_second = np.bincount(np.floor(t).astype(int), minlength=10)
    assert (per_second == rate_hz).all()
    # Each sample is taken at the first plant step at or after its grid time k / rate_hz.
    grid = np.arange(len(t)) / rate_hz
    assert np.all(t >= grid - 1e-9)
    assert np.all(t - grid < PLANT_DT_S + 1e-9)


def test_no_work_between_samples() -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=30.0), seed=0)
    assert sensor.sample(0.0, [0, 0, 0]) is not None
    # Between due times the position is not even read: a bad one passes unnoticed.
    assert sensor.sample(0.01, None) is None
    assert sensor.next_sample_s == pytest.approx(1 / 30)
    with pytest.raises(ShapeError):
        sensor.sample(0.04, None)


def test_noise_mean_and_std() -> None:
    sigma = 0.0005
    rate = 90.0
    sensor = PositionSensor(SensorConfig(rate_hz=rate, noise_std_m=sigma), seed=7)
    truth = np.array([0.01, -0.02, -0.23])
    n = 20_000
    z = []
    for k in range(n):
        t = k / rate
        sensor.sample(t, truth)
        z.extend(m.position_m for m in sensor.deliver(t))
    err = np.array(z) - truth
    assert err.shape == (n, 3)
    std = err.std(axis=0, ddof=1)
    # Seeds 0–19 (AMD EPYC), the worst axis: std within 0.3–1.3 % of σ, the mean 0.5–2.2
    # standard errors, correlations 0.002–0.018; the bounds are 2× the worst.
    assert np.all(np.abs(std / sigma - 1.0) < 0.03), std / sigma
    assert np.all(np.abs(err.mean(axis=0)) < 4.5 * sigma / math.sqrt(n))
    # Axes are independent.
    corr = np.corrcoef(err.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.04)


def test_zero_noise_is_exact() -> None:
    sensor = PositionSensor(SensorConfig(noise_std_m=0.0), seed=0)
    m = sensor.sample(0.0, [0.1, 0.2, 0.3])
    assert np.array_equal(m.position_m, [0.1, 0.2, 0.3])
    assert not m.position_m.flags.writeable


@pytest.mark.parametrize("latency_s", [0.0, 0.004, 0.05, 0.1234])
def test_latency_delays_delivery_exactly(latency_s: float) -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=60.0, latency_s=latency_s), seed=2)
    got = run_plant(sensor, 3.0)
    # 180 samples taken; only those of the last latency_s (+ one plant step) are in flight.
    assert sensor.samples_taken == 180
    assert len(got) + sensor.pending == 180
    assert sensor.pending <= math.ceil((latency_s + PLANT_DT_S) * 60.0)
    for t_plant, m in got:
        assert m.t_delivered_s == pytest.approx(m.t_measured_s + latency_s, abs=1e-12)
        # Delivered at the first plant step at or after the delivery time, never before.
        assert t_plant >= m.t_delivered_s - 1e-9
        assert t_plant - m.t_delivered_s < PLANT_DT_S + 1e-9


def test_latency_on_the_plant_grid_is_exact() -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=100.0, latency_s=0.03), seed=0)
    m = sensor.sample(0.0, [0, 0, 0])
    assert sensor.deliver(0.029) == []
    assert sensor.deliver(0.0299999) == []
    assert sensor.deliver(0.03) == [m]
    assert sensor.pending == 0


def test_dropouts_reduce_the_count_by_the_probability() -> None:
    p_drop = 0.3
    rate = 90.0
    n = 20_000
    sensor = PositionSensor(SensorConfig(rate_hz=rate, dropout_probability=p_drop), seed=3)
    delivered = 0
    for k in range(n):
        sensor.sample(k / rate, [0, 0, 0])
        delivered += len(sensor.deliver(k / rate))
    assert sensor.samples_taken == n
    assert sensor.samples_dropped == n - delivered
    binomial_sd = math.sqrt(n * p_drop * (1 - p_drop))
    assert abs(delivered - (1 - p_drop) * n) < 4 * binomial_sd


def test_dropouts_do_not_reshuffle_the_noise() -> None:
    def stream(p_drop: float) -> dict[float, np.ndarray]:
        sensor = PositionSensor(SensorConfig(dropout_probability=p_drop), seed=11)
        got = run_plant(sensor, 2.0)
        return {m.t_measured_s: m.position_m for _, m in got}

    full, thinned = stream(0.0), stream(0.5)
    assert 0 < len(thinned) < len(full)
    for t, z in thinned.items():
        assert np.array_equal(z, full[t])


def test_same_seed_same_stream() -> None:
    cfg = SensorConfig(dropout_probability=0.2, latency_s=0.01)
    a = run_plant(PositionSensor(cfg, seed=5), 1.0)
    b = run_plant(PositionSensor(cfg, seed=5), 1.0)
    c = run_plant(PositionSensor(cfg, seed=6), 1.0)
    assert len(a) > 50  # about 90 samples a second, a fifth dropped
    assert [(t, m.t_measured_s) for t, m in a] == [(t, m.t_measured_s) for t, m in b]
    assert all(
        np.array_equal(x.position_m, y.position_m) for (_, x), (_, y) in zip(a, b, strict=True)
    )
    assert not all(
        np.array_equal(x.position_m, y.position_m) for (_, x), (_, y) in zip(a, c, strict=True)
    )


@pytest.mark.parametrize("latency_s", [0.0, 0.05])
def test_outage_delivers_nothing_inside_the_window(latency_s: float) -> None:
    window = (2.0, 3.0)
    cfg = SensorConfig(rate_hz=90.0, latency_s=latency_s, outages=[window, (4.0, 4.5)])
    sensor = PositionSensor(cfg, seed=4)
    got = run_plant(sensor, 6.0)
    for t_plant, m in got:
        for t0, t1 in cfg.outages:
            assert not t0 <= t_plant < t1
            assert not t0 <= m.t_measured_s < t1
            assert not t0 <= m.t_delivered_s < t1
    assert sensor.samples_in_outage > 0
    # Delivery resumes right after the window (and after the latency, for samples taken in it).
    first_after = min(t for t, _ in got if t >= window[1])
    assert first_after - window[1] <= latency_s + 1 / 90 + PLANT_DT_S
    # Nothing else was lost.
    assert sensor.samples_taken == len(got) + sensor.samples_in_outage + sensor.pending


def test_reconfigure_keeps_the_queue_and_changes_rate_and_noise() -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=90.0, latency_s=0.1), seed=8)
    first = run_plant(sensor, 5.0)
    in_flight = sensor.pending
    assert in_flight == 9  # 0.1 s of samples at 90 Hz
    sensor.reconfigure(SensorConfig(rate_hz=30.0, noise_std_m=0.002, latency_s=0.1))
    second = run_plant(sensor, 5.0, t0_s=5.0)
    old = [m for _, m in second if m.t_measured_s < 5.0]
    new = [m for _, m in second if m.t_measured_s >= 5.0]
    assert len(old) == in_flight
    assert all(m.noise_std_m == 0.0005 for m in old)
    assert all(m.noise_std_m == 0.002 for m in new)
    assert len(first) + len(old) == 450
    # 30 Hz from t = 5 s: the grid after the last sample, minus what is still in flight.
    assert len(new) + sensor.pending == 150
    gaps = np.diff([m.t_measured_s for m in old + new])
    assert gaps.max() <= 1 / 30 + PLANT_DT_S + 1e-9


def test_reconfigure_shorter_latency_may_overtake() -> None:
    sensor = PositionSensor(SensorConfig(rate_hz=100.0, latency_s=0.2), seed=0)
    a = sensor.sample(0.0, [0, 0, 0])
    sensor.reconfigure(SensorConfig(rate_hz=100.0, latency_s=0.0))
    b = sensor.sample(0.01, [0, 0, 0])
    assert sensor.deliver(0.01) == [b]
    assert sensor.deliver(0.2) == [a]


def test_reset_restarts_the_clock() -> None:
    sensor = PositionSensor(SensorConfig(latency_s=0.05), seed=0)
    run_plant(sensor, 1.0)
    assert sensor.pending > 0
    sensor.reset()
    assert sensor.pending == 0 and sensor.samples_taken == 0
    assert sensor.sample(0.0, [0, 0, 0]) is not None


@pytest.mark.parametrize(
    ("kwargs", "error", "argument"),
    [
        ({"rate_hz": 0.0}, OutOfRangeError, "rate_hz"),
        ({"rate_hz": 5000.0}, OutOfRangeError, "rate_hz"),
        ({"rate_hz": "fast"}, OutOfRangeError, "rate_hz"),
        ({"noise_std_m": -1e-4}, OutOfRangeError, "noise_std_m"),
        ({"noise_std_m": math.nan}, NonFiniteError, "noise_std_m"),
        ({"latency_s": -0.01}, OutOfRangeError, "latency_s"),
        ({"latency_s": math.inf}, NonFiniteError, "latency_s"),
        ({"dropout_probability": 1.5}, OutOfRangeError, "dropout_probability"),
        ({"outages": [(3.0, 2.0)]}, OutOfRangeError, "outages"),
        ({"outages": [(1.0,)]}, ShapeError, "outages"),
        ({"outages": 5}, ShapeError, "outages"),
        ({"outages": [(0.0, math.nan)]}, NonFiniteError, "outages"),
        ({"heading_noise_std_rad": -0.01}, OutOfRangeError, "heading_noise_std_rad"),
        ({"heading_noise_std_rad": 1.0}, OutOfRangeError, "heading_noise_std_rad"),
        ({"heading_sensing": "yes"}, OutOfRangeError, "heading_sensing"),
    ],
)
def test_bad_config_raises_typed_errors(kwargs, error, argument) -> None:
    with pytest.raises(error) as info:
        SensorConfig(**kwargs)
    assert info.value.argument == argument
    assert isinstance(info.value, InvalidInputError)


def test_bad_sample_inputs_raise_typed_errors() -> None:
    sensor = PositionSensor(seed=0)
    with pytest.raises(ShapeError):
        sensor.sample(0.0, [0.0, 0.0])
    sensor.reset()
    with pytest.raises(NonFiniteError):
        sensor.sample(0.0, [0.0, math.nan, 0.0])
    sensor.reset()
    sensor.sample(1.0, [0, 0, 0])
    with pytest.raises(OutOfRangeError) as info:
        sensor.sample(0.5, [0, 0, 0])
    assert info.value.argument == "t_s"
    with pytest.raises(NonFiniteError):
        sensor.sample(math.nan, [0, 0, 0])
    with pytest.raises(NonFiniteError):
        sensor.deliver(math.nan)
    with pytest.raises(OutOfRangeError):
        sensor.reconfigure({"rate_hz": 30})
    with pytest.raises(OutOfRangeError):
        PositionSensor({"rate_hz": 30})


HEADING = np.array([0.6, 0.0, -0.8])


def heading_stream(cfg: SensorConfig, seed: int, seconds: float) -> list[Measurement]:
    sensor = PositionSensor(cfg, seed=seed)
    out = []
    for i in range(round(seconds / PLANT_DT_S)):
        t = i * PLANT_DT_S
        sensor.sample(t, [0.01, -0.02, -0.23], HEADING)
        out.extend(sensor.deliver(t))
    return out


def test_heading_noise_is_sigma_per_tangent_axis_and_unbiased() -> None:
    got = heading_stream(SensorConfig(heading_sensing=True), seed=9, seconds=100.0)
    z = np.array([m.heading for m in got])
    assert len(z) == 9000 and np.allclose(np.linalg.norm(z, axis=1), 1.0)
    assert all(m.heading_noise_std_rad == HEADING_NOISE_STD_RAD for m in got)
    # Tangent components in an orthonormal basis at the true heading (small angles).
    e1 = np.array([0.0, 1.0, 0.0])
    e2 = np.cross(HEADING, e1)
    comps = np.stack([z @ e1, z @ e2], axis=1)
    std = comps.std(axis=0, ddof=1)
    assert np.all(np.abs(std / HEADING_NOISE_STD_RAD - 1.0) < 0.04), std
    assert np.all(np.abs(comps.mean(axis=0)) < 4 * HEADING_NOISE_STD_RAD / math.sqrt(len(z)))
    assert abs(np.corrcoef(comps.T)[0, 1]) < 0.04
    angles = np.arccos(np.clip(z @ HEADING, -1.0, 1.0))
    # The angle is Rayleigh distributed: mean σ √(π/2).
    assert abs(angles.mean() / (HEADING_NOISE_STD_RAD * math.sqrt(math.pi / 2)) - 1.0) < 0.03


def test_heading_sensing_leaves_the_position_stream_as_it_was() -> None:
    cfg = SensorConfig(dropout_probability=0.2, latency_s=0.02)
    off = heading_stream(cfg, seed=12, seconds=2.0)
    on = heading_stream(SensorConfig(**{**_fields(cfg), "heading_sensing": True}), 12, 2.0)
    assert len(off) == len(on) > 100
    for a, b in zip(off, on, strict=True):
        assert a.t_measured_s == b.t_measured_s and a.t_delivered_s == b.t_delivered_s
        assert np.array_equal(a.position_m, b.position_m)
        assert a.heading is None and b.heading is not None and not b.heading.flags.writeable


def _fields(cfg: SensorConfig) -> dict:
    return {name: getattr(cfg, name) for name in cfg.__slots__}


def test_heading_travels_with_its_position_sample_and_zero_noise_is_exact() -> None:
    sensor = PositionSensor(SensorConfig(heading_sensing=True, heading_noise_std_rad=0.0), seed=0)
    m = sensor.sample(0.0, [0.0, 0.0, -0.2], HEADING)
    assert np.array_equal(m.heading, HEADING) and m.heading_noise_std_rad == 0.0
    # Without heading sensing the heading is not even read.
    assert PositionSensor(SensorConfig(), seed=0).sample(0.0, [0, 0, 0], None).heading is None
    with pytest.raises(NotUnitVectorError):
        PositionSensor(SensorConfig(heading_sensing=True), seed=0).sample(0.0, [0, 0, 0], [1, 1, 0])
    with pytest.raises(ShapeError) as info:  # heading sensing needs the true heading
        PositionSensor(SensorConfig(heading_sensing=True), seed=0).sample(0.0, [0, 0, 0], None)
    assert info.value.argument == "true_heading"
