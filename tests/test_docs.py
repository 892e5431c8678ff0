"""The documentation site builds strictly (a broken link, heading, snippet or API reference
fails it), and the README and the performance table stay where the docs say they are."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def test_mkdocs_build_strict(tmp_path: Path) -> None:
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": str(ROOT)}
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    log = proc.stdout + proc.stderr
    problems = [line for line in log.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert proc.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(problems or [log])
    assert not problems, "\n".join(problems)
    protocol = (site / "protocol" / "index.html").read_text()
    assert 'id="server.protocol.State"' in protocol  # generated from server/protocol.py
    assert (site / "images" / "console.png").stat().st_size > 10_000  # the README's screenshot


def test_the_build_is_strict_about_links_and_anchors() -> None:
    """What makes a broken link fail: strict mode and the link validation's levels."""
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    assert config["strict"] is True
    for key in ("omitted_files", "unrecognized_links", "anchors", "not_found"):
        assert config["validation"][key] == "warn", key  # a warning fails a strict build
    nav = (ROOT / "mkdocs.yml").read_text()
    assert re.search(r"^\s*- Recording: recording\.md", nav, re.M)  # MCAP, replay, Foxglove


def test_readme_is_the_newcomers_page() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "make run" in readme and "make test" in readme
    assert "![the console](assets/console.png)" in readme
    links = re.findall(r"\]\((docs/[^)#]+)", readme)
    assert links, "the README links to the site's pages"
    for link in links:
        assert (ROOT / link).is_file(), link
    assert len(readme.splitlines()) < 80


def test_the_performance_table_has_one_home() -> None:
    """``python -m bench --docs`` writes between these markers: one page holds them."""
    from bench import __main__ as bench_main

    BEGIN, END, PERFORMANCE_PAGE = bench_main.BEGIN, bench_main.END, bench_main.PERFORMANCE_PAGE
    assert PERFORMANCE_PAGE == ROOT / "docs" / "performance.md"
    holders = [
        p.relative_to(ROOT)
        for p in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
        if BEGIN in p.read_text() or END in p.read_text()
    ]
    assert holders == [Path("docs/performance.md")]
    page = PERFORMANCE_PAGE.read_text()
    assert page.count(BEGIN) == 1 and page.count(END) == 1
    table = page[page.index(BEGIN) : page.index(END)]
    assert "| `actuation_jacobian_us_p50` |" in table
