"""report.html rendered by a headless browser (issue 6): Debian's chromium opens the page
from the file system; every image in its DOM is a PNG it decoded with a non-zero size,
every table has rows of non-empty cells, and the screenshot is not blank and shows the
plots' lines.

Skipped when /usr/bin/chromium is absent, unless INSFMU_REQUIRE_BROWSER=1 (CI sets it
once it has installed chromium), in which case a missing browser is a failure.
"""
from __future__ import annotations

import base64
import json
import os
import re
import struct
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from insfmu.physics.attitude import quat_about_axis, quat_from_rotvec, quat_multiply
from insfmu.study.report import build

CHROMIUM = Path("/usr/bin/chromium")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
TAB_BLUE = np.array([0x1F, 0x77, 0xB4]) / 255  # matplotlib's first line colour


@pytest.fixture(scope="module")
def chromium() -> Path:
    if not CHROMIUM.is_file():
        if os.environ.get("INSFMU_REQUIRE_BROWSER") == "1":
            pytest.fail(f"INSFMU_REQUIRE_BROWSER=1 but {CHROMIUM} is missing (apt-get install chromium)")
        pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium; INSFMU_REQUIRE_BROWSER=1 makes this a failure)")
    return CHROMIUM


def _write_run(folder: Path, stop: float = 400.0, h: float = 1.0) -> None:
    """result.csv + summary.json of a synthetic run: a circular equatorial orbit as the
    truth (body axes turning with it) and a navigation off by errors that grow in time."""
    time = np.arange(0.0, stop + h / 2, h)
    radius, rate = 6.778e6, 1.1e-3
    angle = rate * time
    truth = {"r_i": radius * np.column_stack([np.cos(angle), np.sin(angle), 0 * angle]),
             "v_i": radius * rate * np.column_stack([-np.sin(angle), np.cos(angle), 0 * angle]),
             "q_bi": quat_about_axis(2, angle),
             "omega_ib_b": np.tile([0.0, 0.0, rate], (len(time), 1))}
    truth["dv_i"] = np.vstack([np.zeros((1, 3)), np.diff(truth["v_i"], axis=0)])
    truth["phi_b"] = np.vstack([np.zeros((1, 3)), np.tile([0.0, 0.0, rate * h], (len(time) - 1, 1))])   # ω h about z
    grow = (1.0 + time / 10.0)[:, None]
    nav = {"r_i": truth["r_i"] + grow * [3.0, -1.0, 0.5],
           "v_i": truth["v_i"] + grow * [0.02, 0.01, -0.005],
           "q_bi": quat_multiply(quat_from_rotvec(grow * [1e-4, -2e-4, 5e-5]), truth["q_bi"]),
           "omega_ib_b": truth["omega_ib_b"] + grow * [1e-5, 2e-5, -1e-5],
           "dv_i": truth["dv_i"] + (1e-3 * (1.5 + np.sin(time / 7.0)))[:, None] * [1.0, -0.5, 0.25],
           "phi_b": truth["phi_b"] + 1e-6 * np.sign(time)[:, None] * [1.0, 0.0, -1.0]}
    columns, data = ["time"], [time]
    for component, values in (("Trajectory", truth), ("Strapdown", nav)):
        for name, array in values.items():
            for k in range(array.shape[1]):
                columns.append(f"{component}.{name}[{k + 1}]")
                data.append(array[:, k])
    columns.append("Strapdown.fixes_used")
    data.append((time >= 36.0).astype(float))
    np.savetxt(folder / "result.csv", np.column_stack(data), fmt="%.17g", delimiter=",",
               header=",".join(columns), comments="")
    summary = {"scenario": "render", "origin": None, "seed": 1, "start_time": 0.0, "stop_time": stop,
               "base_step": h, "algorithm": "gauss-seidel", "wall_time_s": 0.0,
               "components": {name: {"fmu": f"{name}.fmu", "step_size": h, "do_step_calls": len(time) - 1,
                                     "parameters": {}} for name in ("Trajectory", "Strapdown")}}
    (folder / "summary.json").write_text(json.dumps(summary))


class _Page(HTMLParser):
    """The <img> sources and, per <table>, its rows of cell texts."""

    def __init__(self):
        super().__init__()
        self.images: list[dict[str, str]] = []
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.images.append(dict(attrs))
        elif tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th") and self.tables and self.tables[-1]:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk (signature, length 13, 'IHDR', w, h)."""
    assert data[:8] == PNG_SIGNATURE, "not a PNG"
    length, kind, width, height = struct.unpack(">I4sII", data[8:24])
    assert kind == b"IHDR" and length == 13, "PNG without an IHDR first"
    return width, height


def _chromium(browser: Path, profile: Path, *arguments: str) -> subprocess.CompletedProcess:
    command = [str(browser), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={profile}", *arguments]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, f"{' '.join(command)} exited {done.returncode}:\n{done.stderr[-2000:]}"
    return done


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("render")
    _write_run(folder)
    build(folder)
    return folder


def test_every_image_and_table_of_the_rendered_report(chromium, report, tmp_path):
    plots = sorted(path.name for path in report.glob("errors_*.png"))
    assert len(plots) == 5, plots
    dom = _chromium(chromium, tmp_path / "profile", "--virtual-time-budget=5000", "--dump-dom",
                    (report / "report.html").as_uri()).stdout
    page = _Page()
    page.feed(dom)
    assert sorted(image.get("alt", "") for image in page.images) == plots   # each plot once, nothing else
    for image in page.images:
        match = re.fullmatch(r"data:image/png;base64,(.+)", image.get("src", ""), re.S)
        assert match, f"{image.get('alt')}: not an embedded PNG"
        data = base64.b64decode(match.group(1), validate=True)
        width, height = _png_size(data)
        assert width > 0 and height > 0, f"{image['alt']}: {width}×{height}"
        assert data == (report / image["alt"]).read_bytes(), f"{image['alt']}: not the plot written beside it"
    assert len(page.tables) == 3
    for k, table in enumerate(page.tables):
        assert len(table) >= 2, f"table {k} has no body rows"
        widths = {len(row) for row in table}
        assert len(widths) == 1, f"table {k}: rows of different lengths {widths}"
        empty = [(r, c) for r, row in enumerate(table) for c, cell in enumerate(row) if not cell]
        assert not empty, f"table {k}: empty cells at (row, column) {empty}"
    header = page.tables[1][0]
    assert "max |δΔv| [m/s]" in header
    assert all(float(row[header.index("max |δΔv| [m/s]")]) > 0 for row in page.tables[1][1:])


def test_the_browser_decodes_every_image(chromium, report, tmp_path):
    """A copy of the page whose script writes each image's natural size into the DOM once
    loaded: chromium itself decoded every plot."""
    probe = tmp_path / "probe.html"
    script = ("<script>window.addEventListener('load', () => { for (const i of document.images) "
              "{ i.setAttribute('data-natural', i.complete + ' ' + i.naturalWidth + ' ' + i.naturalHeight); } "
              "document.body.setAttribute('data-loaded', 'yes'); });</script>")
    probe.write_text((report / "report.html").read_text().replace("</body>", script + "</body>"))
    dom = _chromium(chromium, tmp_path / "profile", "--virtual-time-budget=5000", "--dump-dom", probe.as_uri()).stdout
    assert 'data-loaded="yes"' in dom, "the page's load event did not run"
    page = _Page()
    page.feed(dom)
    assert len(page.images) == 5
    for image in page.images:
        complete, width, height = image.get("data-natural", "false 0 0").split()
        expected = _png_size((report / image["alt"]).read_bytes())
        assert complete == "true" and (int(width), int(height)) == expected, f"{image['alt']}: {image.get('data-natural')}"


def test_the_screenshot_is_not_blank(chromium, report, tmp_path):
    from matplotlib.image import imread

    shot = tmp_path / "report.png"
    _chromium(chromium, tmp_path / "profile", "--virtual-time-budget=5000", f"--screenshot={shot}",
              "--window-size=1280,4000", "--hide-scrollbars", (report / "report.html").as_uri())
    pixels = imread(shot)[..., :3]
    assert pixels.shape[:2] == (4000, 1280)
    assert np.ptp(pixels) > 0.5, "the screenshot is a single colour"
    background = np.all(pixels > 0.98, axis=-1).mean()
    assert background < 0.97, f"{background:.1%} of the screenshot is white"
    blue = np.all(np.abs(pixels - TAB_BLUE) < 0.08, axis=-1).sum()
    assert blue > 500, f"only {blue} pixels of the plots' first line colour: the plots are not painted"
