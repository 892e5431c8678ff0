"""A trainee's report: an HTML page with the attempts, each drill's CUSUM learning curve
(:mod:`sim.training.cusum`) and per-metric trends, as PNG plots beside it (no network needed).

Only ended attempts (passed or failed) are trials of the learning curve; started (the backend
was killed) and aborted ones are listed, not counted. A failure is an attempt not passed.
"""

from __future__ import annotations

import html
from pathlib import Path

from sim.training.cusum import CusumParameters, cusum
from sim.training.drills import DrillName
from sim.training.records import TRIAL_STATUSES, Attempt, TrainingStore

#: Metrics drawn as trends: (key in the metrics, axis label).
TREND_METRICS = (
    ("time_s", "time [s]"),
    ("score", "overall score"),
    ("path_length_m", "path length [m]"),
    ("smoothness", "normalized jerk"),
    ("refusals", "gate refusals"),
    ("contact_s", "wall contact [s]"),
)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _trials(attempts: list[Attempt]) -> list[Attempt]:
    return [a for a in attempts if a.status in TRIAL_STATUSES]


def plot_cusum(trials: list[Attempt], params: CusumParameters, title: str, path: Path) -> None:
    """The CUSUM of ``trials`` with its limits h0 (acceptable) and h1 (unacceptable)."""
    plt = _plt()
    curve = cusum([not a.passed for a in trials], params)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    ax.plot(range(1, len(curve.values) + 1), curve.values, "o-", lw=1.2, label="CUSUM")
    ax.axhline(params.h1, color="tab:red", ls="--", label=f"h1 = {params.h1:.2f}")
    ax.axhline(params.h0, color="tab:green", ls="--", label=f"h0 = {params.h0:.2f}")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("attempt")
    ax.set_ylabel("CUSUM")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_trends(trials: list[Attempt], title: str, path: Path) -> None:
    """Each :data:`TREND_METRICS` over the attempts."""
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), dpi=100)
    x = list(range(1, len(trials) + 1))
    for ax, (key, label) in zip(axes.ravel(), TREND_METRICS, strict=True):
        y = [(a.score if key == "score" else (a.metrics or {}).get(key)) for a in trials]
        pts = [(i, v) for i, v in zip(x, y, strict=True) if isinstance(v, int | float)]
        if pts:
            ax.plot(*zip(*pts, strict=True), "o-", lw=1.0)
        ax.set_xlabel("attempt")
        ax.set_ylabel(label)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_report(
    store: TrainingStore, trainee: str, out: Path, params: CusumParameters | None = None
) -> Path:
    """Write ``out/index.html`` and its plots for ``trainee`` (with the default CUSUM design
    unless ``params``); the page's path. The id is escaped on the page and kept out of the
    plots and file names (any text may be a trainee id)."""
    params = params or CusumParameters()
    out.mkdir(parents=True, exist_ok=True)
    attempts = store.attempts(trainee)
    name = html.escape(trainee)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>magcap training: {name}</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}</style></head><body>",
        f"<h1>Training report: {name}</h1>",
        f"<p>{len(attempts)} attempts. CUSUM: acceptable failure rate p0 = {params.p0}, "
        f"unacceptable p1 = {params.p1}, α = {params.alpha}, β = {params.beta} (s = "
        f"{params.s:.4f}, h0 = {params.h0:.3f}, h1 = {params.h1:.3f}); a failure is an attempt "
        "not passed; crossing h0 downward: proficient.</p>",
    ]
    for drill in DrillName:
        mine = [a for a in attempts if a.drill == drill.value]
        if not mine:
            continue
        trials = _trials(mine)
        parts.append(f"<h2>{drill.value}</h2>")
        if trials:
            curve = cusum([not a.passed for a in trials], params)
            plot_cusum(trials, params, f"{drill.value}: CUSUM", out / f"{drill.value}_cusum.png")
            plot_trends(trials, f"{drill.value}: trends", out / f"{drill.value}_trends.png")
            verdict = (
                f"proficient at attempt {curve.proficient_at}"
                if curve.proficient_at
                else "not yet proficient"
            )
            if curve.unacceptable_at:
                verdict += f"; unacceptable failure rate signalled at {curve.unacceptable_at}"
            parts += [
                f"<p>{len(trials)} trials, {sum(a.passed for a in trials)} passed: {verdict}.</p>",
                f"<img src='{drill.value}_cusum.png' alt='CUSUM of {drill.value}'>",
                f"<img src='{drill.value}_trends.png' alt='trends of {drill.value}'>",
            ]
        parts.append(
            "<table><tr><th>#</th><th>started</th><th>seed</th><th>status</th><th>time [s]</th>"
            "<th>score</th></tr>"
        )
        for a in mine:
            t = "" if a.time_s is None else f"{a.time_s:.1f}"
            sc = "" if a.score is None else f"{a.score:.1f}"
            parts.append(
                f"<tr><td>{a.id}</td><td>{html.escape(a.started_at)}</td><td>{a.seed}</td>"
                f"<td>{a.status.value}</td><td>{t}</td><td>{sc}</td></tr>"
            )
        parts.append("</table>")
    parts.append("</body></html>")
    page = out / "index.html"
    page.write_text("\n".join(parts), encoding="utf-8")
    return page
