"""The report of a run folder: error plots, segment maxima, requirement table, report.html.

``insfmu report DIR`` reads ``DIR/result.csv`` and ``DIR/summary.json`` (written by
``insfmu run``), computes the errors of :mod:`insfmu.study.analysis`, and writes

* ``errors_position.png``, ``errors_velocity.png``, ``errors_attitude.png``,
  ``errors_rate.png``, ``errors_velocity_increment.png`` (δΔv_b, the error of the
  velocity increment over the last INS interval, sensor axes): the signed error per axis
  against time on a linear scale, one panel per mission phase (each with its own scale:
  the errors span decades from release to orbit), the requirement's bounds drawn where
  DESIGN §7 has one (attitude, attitude rate, speed increment);
* ``report.json``: the segment maxima and the requirement table (also added to
  ``summary.json`` under ``report``);
* ``report.html``: one self-contained page (plots embedded as data URIs, tables, the
  scenario and its parameters) that opens from the file system.

Every file is written atomically.
"""
from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.results import read_csv
from insfmu.study import analysis

#: the files the report writes into a run's folder (glob patterns)
REPORT_FILES = ("errors_*.png", "report.json", "report.html")
#: mission phases of DESIGN §4, from the trajectory parameters: (label, start key, end key)
PHASES = [("free fall", None, "t_stage1_start"), ("stage 1", "t_stage1_start", "t_stage1_end"),
          ("stage 2", "t_stage1_end", "t_stage2_end"), ("coast", "t_stage2_end", "t_stage3_start"),
          ("stage 3", "t_stage3_start", "t_stage3_end"), ("orbit", "t_stage3_end", "t_spin_start"),
          ("spin, release, turn", "t_spin_start", "t_turn_end")]


def mission_phases(parameters: dict) -> list[tuple[str, float, float]]:
    """(label, start, end) of the Aldebaran phases with the run's trajectory parameters."""
    from trajectory_fmu.trajectory import default_parameters
    values = {**default_parameters(), **parameters}
    if values.get("motion", "aldebaran") != "aldebaran":
        return []
    return [(label, 0.0 if start is None else float(values[start]), float(values[end]))
            for label, start, end in PHASES]


def _axes(time, phases):
    """A figure and axes with the mission phases shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(9, 4.2), dpi=100, layout="constrained")
    span = time[-1] - time[0]
    for k, (label, start, end) in enumerate(phases):
        start, end = max(start, time[0]), min(end, time[-1])
        if end <= start:
            continue
        axes.axvspan(start, end, color=("#e6e6e6", "#f6f6f6")[k % 2], zorder=0)
        wide = end - start > 0.12 * span
        axes.text((start + end) / 2, 0.98, label, transform=axes.get_xaxis_transform(), ha="center", va="top",
                  fontsize=7, rotation=0 if wide else 90, color="#555555")
    return figure, axes


def _png(figure, axes, time, ylabel: str, title: str) -> bytes:
    import matplotlib.pyplot as plt

    axes.set_xlabel("time since release [s]")
    axes.set_ylabel(ylabel)
    axes.set_title(title, fontsize=10)
    axes.set_xlim(time[0], time[-1])
    axes.grid(True, which="major", alpha=0.4)
    axes.legend(fontsize=8, loc="lower right")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return buffer.getvalue()


def phase_panels(time, series: dict[str, np.ndarray], ylabel: str, phases, title: str,
                 bounds: dict[str, float] | None = None) -> bytes:
    """Each series (signed) against time, one linear panel per mission phase (the whole
    run when there are none), scaled to its data, with ±bound lines in the series' colour
    where ``bounds`` gives one (a requirement of DESIGN §7) and the panel reaches it; a
    bound beyond the panel is written in it with the margin."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spans = [(label, max(start, time[0]), min(end, time[-1])) for label, start, end in phases
             if min(end, time[-1]) > max(start, time[0])] or [("whole run", time[0], time[-1])]
    columns = min(len(spans), 4)
    rows = -(-len(spans) // columns)
    figure, grid = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows + 0.6), dpi=100,
                                layout="constrained", squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, start, end) in enumerate(spans):
        axes = grid[k // columns][k % columns]
        inside = (time >= start) & (time <= end)
        largest = max((float(np.max(np.abs(v[inside]))) for v in series.values() if inside.any()), default=0.0)
        reach = 1.15 * largest if largest > 0 else 1.0
        off_scale = []
        for j, (name, values) in enumerate(series.items()):
            colour = colours[j % len(colours)]
            axes.plot(time[inside], values[inside], linewidth=1.2, color=colour, label=name)
            bound = (bounds or {}).get(name)
            if bound is not None and bound <= reach:
                for sign in (1, -1):
                    axes.axhline(sign * bound, color=colour, linestyle="--", linewidth=0.7)
            elif bound is not None:
                off_scale.append(bound / largest if largest > 0 else np.inf)
        axes.set_ylim(-reach, reach)
        if off_scale:
            axes.text(0.02, 0.03, f"requirement off scale: ≥ {min(off_scale):.1f}× the error", fontsize=6,
                      transform=axes.transAxes, color="#555555", va="bottom", in_layout=False, clip_on=True)
        axes.set_title(f"{label} ({start:.0f}–{end:.0f} s)", fontsize=8)
        axes.tick_params(labelsize=7)
        axes.grid(True, alpha=0.4)
    for k in range(len(spans), rows * columns):
        grid[k // columns][k % columns].axis("off")
    handles, labels = grid[0][0].get_legend_handles_labels()
    if bounds:
        handles.append(matplotlib.lines.Line2D([], [], color="#555555", linestyle="--", linewidth=0.7))
        labels.append("requirement (DESIGN §7)")
    figure.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=8)
    figure.supylabel(ylabel, fontsize=8)
    figure.suptitle(f"{title}, against time since release [s]", fontsize=10)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return buffer.getvalue()


def envelope_figure(time, low, median, high, largest, ylabel: str, phases, title: str) -> bytes:
    """A quantity's distribution over the runs of a campaign against time: the band between
    two percentiles (``low``, ``high``), the median and the largest value, log scale."""
    figure, axes = _axes(time, phases)
    floor = 1e-12
    axes.fill_between(time, np.maximum(low, floor), np.maximum(high, floor), alpha=0.35, color="#1f77b4",
                      linewidth=0, label="5–95 % of the runs")
    axes.semilogy(time, np.maximum(median, floor), color="#1f77b4", linewidth=0.9, label="median")
    axes.semilogy(time, np.maximum(largest, floor), color="#d62728", linewidth=0.7, linestyle="--", label="largest")
    return _png(figure, axes, time, ylabel, title)


def isa_parameters(bound: dict | None) -> dict | None:
    """The effective ISA parameters of a component bound with ``bound`` (its preset and
    bindings; None: the run has no such component)."""
    if bound is None:
        return None
    from imu_fmu.presets import resolve_parameters
    return resolve_parameters(bound)


def _isa_parameters(summary: dict, component: str) -> dict | None:
    return isa_parameters(summary["components"].get(component, {}).get("parameters"))


def build(folder: Path, truth: str = "Trajectory", nav: str = "Strapdown", isa: str = "ImuSensor") -> dict:
    """Write the report files of the run in ``folder``; returns the report's figures."""
    folder = Path(folder)
    for name in ("result.csv", "summary.json"):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"{folder}: no {name}; run the scenario first (insfmu run SCENARIO --out {folder})")
    columns, table = read_csv(folder / "result.csv")
    summary = json.loads((folder / "summary.json").read_text())
    e = analysis.errors(columns, table, truth, nav)
    maxima = analysis.segment_maxima(e, analysis.segments(columns, table, nav))
    rows = analysis.requirements(e, _isa_parameters(summary, isa))
    phases = mission_phases(summary["components"].get(truth, {}).get("parameters", {}))
    deg = 180 / np.pi
    limits = {r.name: r.limit for r in rows}
    axes3 = ("roll", "pitch", "yaw")
    plots = {
        "errors_position.png": phase_panels(e.time, {f"δr {a}": e.position_rsw[:, k] for k, a in enumerate("RSW")},
                                            "position error [m]", phases,
                                            "Position error (R radial, S along-track, W cross-track)"),
        "errors_velocity.png": phase_panels(e.time, {f"δv {a}": e.velocity_rsw[:, k] for k, a in enumerate("RSW")},
                                            "velocity error [m/s]", phases, "Velocity error (RSW)"),
        "errors_attitude.png": phase_panels(e.time, {a: e.attitude_b[:, k] * deg for k, a in enumerate(axes3)},
                                            "attitude error [deg]", phases, "Attitude error (body axes)",
                                            {a: limits[f"attitude {a}"] for a in axes3}),
        # row 0 is before the first interval (no rate or increment yet)
        "errors_rate.png": phase_panels(e.time[1:], {a: e.rate_b[1:, k] * deg for k, a in enumerate(axes3)},
                                        "attitude-rate error [deg/s]", phases, "Attitude-rate error",
                                        {a: limits[f"attitude rate {a}"] for a in axes3}),
        "errors_velocity_increment.png": phase_panels(
            e.time[1:], {f"δΔv {a}": e.velocity_increment_b[1:, k] for k, a in enumerate("xyz")},
            "velocity-increment error [m/s]", phases,
            "Velocity-increment error over the last INS interval (sensor axes)",
            {f"δΔv {a}": limits["speed increment (per interval, sensor axes)"] for a in "xyz"}),
    }
    for name, png in plots.items():
        atomic_write(folder / name, lambda stream, png=png: stream.write(png), binary=True)
    figures = {"segments": maxima,
               "requirements": [{"name": r.name, "limit": r.limit, "unit": r.unit, "value": r.value,
                                 "margin": r.margin, "passed": r.passed} for r in rows],
               "final": {"position": float(np.linalg.norm(e.position_i[-1])),
                         "velocity": float(np.linalg.norm(e.velocity_i[-1])),
                         "attitude": float(np.linalg.norm(e.attitude_b[-1])),
                         **{f"{q}_{a}": float(getattr(e, f"{q}_rsw")[-1, k])
                            for q in ("position", "velocity") for k, a in enumerate("RSW")}}}
    atomic_write(folder / "report.json", lambda s: json.dump(figures, s, indent=2))
    atomic_write(folder / "summary.json", lambda s: json.dump({**summary, "report": figures}, s, indent=2))
    atomic_write(folder / "report.html", lambda s: s.write(_html(summary, figures, plots)))
    return figures


def text_tables(figures: dict) -> str:
    """The segment maxima and the requirement table as plain text."""
    lines = [f"{'segment':34} {'from':>7} {'to':>7} {'max |δr| m':>11} {'max |δv| m/s':>13} "
             f"{'max |δΔv| m/s':>14} {'roll °':>8} {'pitch °':>8} {'yaw °':>8}"]
    deg = 180 / np.pi
    for name, m in figures["segments"].items():
        lines.append(f"{name:34} {m['start']:7.0f} {m['end']:7.0f} {m['position']:11.4g} {m['velocity']:13.4g} "
                     f"{m['velocity_increment']:14.4g} {m['roll'] * deg:8.3g} {m['pitch'] * deg:8.3g} {m['yaw'] * deg:8.3g}")
    width = max([len("requirement (DESIGN §7)")] + [len(r["name"]) for r in figures["requirements"]])
    lines += ["", f"{'requirement (DESIGN §7)':{width}} {'limit':>10} {'value':>11} {'margin':>11}  result"]
    for r in figures["requirements"]:
        value = "—" if r["value"] is None else f"{r['value']:.4g}"
        margin = "—" if r["margin"] is None else f"{r['margin']:.4g}"
        verdict = {True: "pass", False: "FAIL", None: "not measured"}[r["passed"]]
        lines.append(f"{r['name']:{width}} {r['limit']:10.4g} {value:>11} {margin:>11}  {verdict} [{r['unit']}]")
    return "\n".join(lines)


def _html(summary: dict, figures: dict, plots: dict[str, bytes]) -> str:
    def table(header, rows):
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
        return f"<table><tr>{head}</tr>{body}</table>"

    deg = 180 / np.pi
    segments = table(["segment", "from [s]", "to [s]", "max |δr| [m]", "max |δv| [m/s]", "max |δΔv| [m/s]",
                      "roll [°]", "pitch [°]", "yaw [°]"],
                     [[n, f"{m['start']:.0f}", f"{m['end']:.0f}", f"{m['position']:.4g}", f"{m['velocity']:.4g}",
                       f"{m['velocity_increment']:.4g}",
                       f"{m['roll'] * deg:.3g}", f"{m['pitch'] * deg:.3g}", f"{m['yaw'] * deg:.3g}"]
                      for n, m in figures["segments"].items()])
    requirements = table(["requirement", "limit", "unit", "value", "margin", "result"],
                         [[r["name"], f"{r['limit']:.4g}", r["unit"], "—" if r["value"] is None else f"{r['value']:.4g}",
                           "—" if r["margin"] is None else f"{r['margin']:.4g}",
                           {True: "pass", False: "FAIL", None: "not measured"}[r["passed"]]]
                          for r in figures["requirements"]])
    images = "".join(f'<figure><img alt="{name}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'
                     f"<figcaption>{name}</figcaption></figure>" for name, png in plots.items())
    components = table(["component", "FMU", "step [s]", "doStep calls", "parameters"],
                       [[n, Path(c["fmu"]).name, f"{c['step_size']:g}", c["do_step_calls"],
                         ", ".join(f"{k}={v}" for k, v in c["parameters"].items()) or "(defaults)"]
                        for n, c in summary["components"].items()])
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>insfmu report: {html.escape(summary['scenario'])}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}table{{border-collapse:collapse;margin:1em 0}}
td,th{{border:1px solid #bbb;padding:2px 6px;font-size:90%;text-align:right}}td:first-child{{text-align:left}}
img{{max-width:100%}}</style></head><body>
<h1>Scenario {html.escape(summary['scenario'])}</h1>
<p>{html.escape(str(summary.get('origin')))} — seed {summary['seed']}, {summary['start_time']:g}–{summary['stop_time']:g} s,
base step {summary['base_step']:g} s, {summary['algorithm']}, {summary['wall_time_s']:.1f} s wall.</p>
<h2>Requirements (DESIGN §7)</h2>{requirements}
<h2>Maximum errors per segment</h2>{segments}
<h2>Errors against time</h2>{images}
<h2>Components and parameters</h2>{components}
</body></html>
"""
