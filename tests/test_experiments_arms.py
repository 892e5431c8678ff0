"""``python -m sim.experiments arms``: the lattice and the lumen points are what they claim, the
UR5's row has every figure and the table shows it, and bad counts are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim.anatomy.assets import default_stomach_sdf
from sim.experiments.arms import LUMEN_CLEARANCE_M, fibonacci_sphere, lumen_points, main


def test_the_fibonacci_lattice_is_unit_and_even() -> None:
    h = fibonacci_sphere(200)
    np.testing.assert_allclose(np.linalg.norm(h, axis=1), 1.0, atol=1e-12)
    # Even: every octant holds an eighth of the points (±30 %), the mean is the centre.
    octant = (h[:, 0] > 0) * 4 + (h[:, 1] > 0) * 2 + (h[:, 2] > 0)
    counts = np.bincount(octant, minlength=8)
    assert counts.min() > 0.7 * 25 and counts.max() < 1.3 * 25, counts
    assert np.linalg.norm(h.mean(axis=0)) < 0.02


def test_lumen_points_lie_inside_the_wall_with_the_clearance() -> None:
    p = lumen_points(100)
    assert len(p) >= 100
    assert (default_stomach_sdf().distance_m(p) <= -LUMEN_CLEARANCE_M).all()


def test_the_ur5s_row_and_table(tmp_path: Path) -> None:
    args = ["--out", str(tmp_path), "--arm", "ur5", "--headings", "20", "--lumen-points", "20"]
    assert main(args) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    row = metrics["ur5"]
    assert row["joints"] == 6 and row["headings"] == 20 and row["lumen_points"] >= 20
    assert metrics["arms_heading_share_ur5"] == row["heading_share"]
    # Shares fall as the threshold rises; the default one is the headline.
    at = list(row["heading_share_at"].values())
    assert at == sorted(at, reverse=True) and at[0] == row["heading_share"]
    assert 0.0 < row["heading_w_min"] <= row["heading_w_median"]
    assert 0.0 < row["rcm_error_mm_mean"] < 4.5
    table = (tmp_path / "summary.md").read_text()
    assert f"| ur5 | 6 | {100 * row['heading_share']:.1f} % |" in table


@pytest.mark.parametrize("bad", [["--headings", "3"], ["--lumen-points", "0"], ["--arm", "kuka"]])
def test_bad_options_are_refused(tmp_path: Path, bad: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as error:
        main(["--out", str(tmp_path), *bad])
    assert error.value.code == 2
    assert bad[0] in capsys.readouterr().err
