"""What the CLI prints: progress bars and tables (rich, on the terminal)."""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

# tables stay readable when piped into a file or CI log (rich would fold them to 80 columns)
console = Console(width=None if sys.stdout.isatty() else 140)
err_console = Console(stderr=True)


@contextlib.contextmanager
def progress_bar(total: int, what: str) -> Iterator[Callable[[str], None]]:
    """A progress bar on stderr, shown on a terminal only (elsewhere it would print nothing but a
    stray blank line, for instance before an error message); yields ``advance(description)``."""
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), console=err_console, disable=not sys.stderr.isatty()) as prog:
        task = prog.add_task(what, total=total)

        def advance(desc: str) -> None:
            prog.update(task, advance=1, description=f"{what}: {desc}")

        yield advance


@contextlib.contextmanager
def progress_fraction(what: str) -> Iterator[Callable[[float], None]]:
    """A progress bar on stderr driven by a fraction in [0, 1]."""
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TimeElapsedColumn(),
                  console=err_console, disable=not sys.stderr.isatty()) as prog:
        task = prog.add_task(what, total=1.0)
        yield lambda f: prog.update(task, completed=f)


def _deg(v: float | None) -> str:
    return "—" if v is None else f"{v:.1f}°"


def print_table(result: dict) -> None:
    """Table I: one row per method, the paper's two rows beside it for reference."""
    cfg = result["config"]
    sensor = cfg.get("subject_sensor", {})
    profile = "kinect-like subject sensor, " if sensor.get("rate_hz") else ""
    t = Table(title=f"Table I — {len(result['clips']) // max(len(result['methods']), 1)} clips, "
                    f"{cfg['vehicle']} vehicle, {profile}seed {cfg['seed']}")
    for col in ("method", "screen error ratio", "viewpoint error", "still / moving", "quality ratio",
                "lost %", "framed %", "jerk² true / ref (m²/s⁶)", "clearance min (m)", "breaches"):
        t.add_column(col, justify="right" if col != "method" else "left")
    rows = list(result["methods"].items())
    if "methods_vision" in result:
        rows = [(f"{n} (geometric)", s) for n, s in rows] + [(f"{n} (vision)", s)
                                                             for n, s in result["methods_vision"].items()]
    for name, s in rows:
        breaches = f"[bold red]{s['safety_breaches']}[/bold red]" if s["safety_breaches"] else "0"
        t.add_row(name, f"{s['screen_error_ratio']:.3f}", f"{s['viewpoint_error_deg']:.1f}°",
                  f"{_deg(s['viewpoint_error_still_deg'])} / {_deg(s['viewpoint_error_moving_deg'])}",
                  f"{s['quality_ratio']:.3f}", f"{100 * s['lost_fraction']:.1f}", f"{100 * s['framed_fraction']:.1f}",
                  f"{s['jerk_sq']:.0f} / {s['reference_jerk_sq']:.0f}", f"{s['clearance_min_m']:.2f}", breaches)
    if "offline_limit" in result:
        t.add_row("[dim]offline limit (the plan itself)[/dim]", "",
                  f"[dim]{result['offline_limit']['viewpoint_error_deg']:.1f}°[/dim]", "", "", "", "", "", "", "")
    for name, s in result["paper_table_i"].items():
        t.add_row(f"[dim]{name}[/dim]", f"[dim]{s['screen_error_ratio']:.3f}[/dim]",
                  f"[dim]{s['viewpoint_error_deg']:.1f}°[/dim]", "", "", "", "", "", "", "")
    console.print(t)
    print_retries(result)
    if "methods_vision" in result:
        d = Table(title="Vision detector against the rendered silhouette (all clips)")
        for col in ("method", "no usable mask %", "followed by colour %", "mask IoU (mean)",
                    "centre error (median px)"):
            d.add_column(col, justify="right" if col != "method" else "left")
        for name, s in result["methods_vision"].items():
            d.add_row(name, f"{100 * s['no_mask_fraction']:.1f}", f"{100 * s['held_by_colour_fraction']:.1f}",
                      _num(s["mask_iou_mean"], ".3f"),
                      _num(s["mask_center_error_median_px"], ".1f"))
        console.print(d)


def print_crew(result: dict) -> None:
    """The crew's table (spec v4 section 10) beside the single drone's: per method, one drone's
    viewpoint error, the crew's cut, edit and best camera (each with its ratio to one drone), the
    shots, another drone in view, the separation and the breaches."""
    crew = result["crew"]
    for label, rows, single in (("solo takes", crew["methods"], result["methods"]),
                                ("couples", crew.get("couples", {}).get("methods", {}),
                                 result.get("couples", {}).get("methods", {}))):
        if not rows:
            continue
        t = Table(title=f"A crew of {crew['drones']} — {label}, viewpoint error (ratio to one drone)")
        for col in ("method", "one drone", "cut (live)", "edit", "best camera", "each camera", "shots (mean s)",
                    "drone in programme / any %", "separation min (m)", "crew / safety breaches"):
            t.add_column(col, justify="right" if col != "method" else "left")
        for name, c in rows.items():
            one = single.get(name, {}).get("viewpoint_error_deg")

            def ratio(v: float, one: float | None = one) -> str:
                return f"{v:.1f}°" + (f" ({v / one:.2f}×)" if one else "")

            breaches = c["crew_breaches"] + c["safety_breaches"]
            t.add_row(name, _num(one, ".1f"), ratio(c["cut_viewpoint_error_deg"]), ratio(c["edit_viewpoint_error_deg"]),
                      ratio(c["best_camera_viewpoint_error_deg"]),
                      " / ".join(f"{e:.1f}" for e in c["camera_viewpoint_error_deg"]),
                      f"{c['shots']} ({c['shot_mean_s']:.1f})",
                      f"{100 * c['drone_in_view_program_fraction']:.1f} / {100 * c['drone_in_view_fraction']:.1f}",
                      f"{c['separation_min_m']:.2f}",
                      f"[bold red]{c['crew_breaches']} / {c['safety_breaches']}[/bold red]" if breaches else "0 / 0")
        console.print(t)


def print_crew_summary(crew: dict, out_dir: str) -> None:
    """One crew's take: the programme's figures and each camera's, and where the files are."""
    t = Table(title=f"{crew['clip']} — a crew of {crew['drones']}, method {crew['method']}")
    t.add_column("figure")
    t.add_column("value", justify="right")
    for label, value in (
            ("cut (live) viewpoint error", f"{crew['cut_viewpoint_error_deg']:.1f}°"),
            ("edit viewpoint error", f"{crew['edit_viewpoint_error_deg']:.1f}°"),
            ("best camera at every frame", f"{crew['best_camera_viewpoint_error_deg']:.1f}°"),
            ("each camera", " / ".join(f"{e:.1f}°" for e in crew["camera_viewpoint_error_deg"])),
            ("shots (mean, shortest)", f"{crew['shots']} ({crew['shot_mean_s']:.1f} s, {crew['shot_min_s']:.1f} s)"),
            ("another drone in the programme / any camera",
             f"{100 * crew['drone_in_view_program_fraction']:.1f} % / {100 * crew['drone_in_view_fraction']:.1f} %"),
            ("separation min by truth", f"{crew['separation_min_m']:.2f} m"),
            ("clearance min by truth", f"{crew['clearance_min_m']:.2f} m"),
            ("crew / safety breaches", f"{crew['crew_breaches']} / {crew['safety_breaches']}")):
        t.add_row(label, value)
    console.print(t)
    console.print(f"wrote {out_dir}/report.html (program.mp4, edit.mp4, multiview.mp4, cut.csv, drone_K/)")


def print_retries(result: dict) -> None:
    """Under a table: every episode flown again (an SITL run that failed), with why it failed."""
    rows = [*result.get("clips", []), *result.get("clips_vision", []), *result.get("couples", {}).get("takes", [])]
    for row in rows:
        for reason in row.get("retry_reasons", []):
            console.print(f"[yellow]flown again[/yellow] on a fresh PX4 SITL instance: {row['clip']} "
                          f"{row['method']} — the first attempt failed: {reason}")


def print_comparison(result: dict) -> None:
    """Each method on the table's vehicle against the compared one (the same clips and seed), and
    the couples table the same way where there is one."""
    cmp = result["compare"]
    ours, theirs = result["config"]["vehicle"], cmp["vehicle"]
    tables = [(result["methods"], cmp, f"the same {len(result['clips']) // max(len(result['methods']), 1)} clips")]
    if "couples" in cmp and "couples" in result:
        n = len({r["clip"] for r in result["couples"]["takes"]})
        tables.append((result["couples"]["methods"], cmp["couples"], f"the couples table, {n} takes"))
    for rows, other_table, what in tables:
        t = Table(title=f"{ours} against {theirs} — {what}, seed {result['config']['seed']}")
        for col in ("method", f"screen error {ours} / {theirs}", "×", f"viewpoint error {ours} / {theirs}", "Δ",
                    f"clearance min {ours} / {theirs} (m)", f"breaches {ours} / {theirs}"):
            t.add_column(col, justify="right" if col != "method" else "left")
        for method, row in rows.items():
            other = other_table["methods"].get(method)
            if other is None:
                continue
            d = other_table["per_method"][method]
            ratio = d["screen_error_ratio"]["ratio"]
            t.add_row(method, f"{row['screen_error_ratio']:.3f} / {other['screen_error_ratio']:.3f}",
                      "—" if ratio is None else f"{ratio:.2f}",
                      f"{row['viewpoint_error_deg']:.1f}° / {other['viewpoint_error_deg']:.1f}°",
                      f"{d['viewpoint_error_deg']['difference']:+.1f}°",
                      f"{row['clearance_min_m']:.2f} / {other['clearance_min_m']:.2f}",
                      f"{row['safety_breaches']} / {other['safety_breaches']}")
        console.print(t)


def print_couples(result: dict) -> None:
    """The couples table (spec v3 section 9): every method filming the couple, ``paper-lead``
    filming the lead alone, each measured on the couple; the couple's offline limit under it."""
    couples = result["couples"]
    n = len({r["clip"] for r in couples["takes"]})
    t = Table(title=f"Couples — {n} takes of several performers, measured on the couple, "
                    f"seed {result['config']['seed']}")
    for col in ("method", "viewpoint error", "screen error ratio", "quality ratio", "both framed %", "occluded %",
                "clearance min to anyone (m)", "breaches"):
        t.add_column(col, justify="right" if col != "method" else "left")
    for name, s in couples["methods"].items():
        breaches = f"[bold red]{s['safety_breaches']}[/bold red]" if s["safety_breaches"] else "0"
        t.add_row(name, f"{s['viewpoint_error_deg']:.1f}°", f"{s['screen_error_ratio']:.3f}",
                  f"{s['quality_ratio']:.3f}", f"{100 * s['both_framed_fraction']:.1f}",
                  f"{100 * s['occluded_fraction']:.1f}",
                  f"{s['clearance_min_m']:.2f}", breaches)
    t.add_row("[dim]offline limit of the couple (the plan itself)[/dim]",
              f"[dim]{couples['offline_limit']['viewpoint_error_deg']:.1f}°[/dim]", "", "", "", "", "", "")
    console.print(t)


def print_sweep(result: dict) -> None:
    """One row per method x setting, pooled over clips and seeds; * marks a Pareto front."""
    vision = result.get("config", {}).get("feedback") == "vision"
    t = Table(title=f"dronecine sweep — {len(result['clips'])} clips, seeds {result['seeds']}"
                    + (", vision feedback" if vision else ""))
    detection_cols = ("no usable mask %", "followed by colour %") if vision else ()
    for col in ("method", "settings", "viewpoint error", "screen error ratio", "jerk² true / ref", "clearance min (m)",
                "breaches", "Pareto (jerk / screen)", *detection_cols):
        t.add_column(col, justify="left" if col in ("method", "settings") else "right")
    for r in result["rows"]:
        setting = " ".join(f"{k}={v:g}" for k, v in r["settings"].items())
        detection = (f"{100 * r.get('no_mask_fraction', float('nan')):.1f}",
                     f"{100 * r.get('held_by_colour_fraction', float('nan')):.1f}") if vision else ()
        t.add_row(r["method"], setting, f"{r['viewpoint_error_deg']:.1f}°",
                  f"{r['screen_error_ratio']:.3f}", f"{r['jerk_sq']:.0f} / {r['reference_jerk_sq']:.0f}",
                  f"{r['clearance_min_m']:.2f}", str(r["safety_breaches"]),
                  f"{'*' if r['pareto_reference_jerk_sq'] else ''} / {'*' if r['pareto_screen_error_ratio'] else ''}",
                  *detection)
    console.print(t)


def print_crew_sweep(result: dict) -> None:
    """A crews' sweep: one row per method x setting; * marks the fronts of the cut's and the edit's
    viewpoint error against another drone in view."""
    t = Table(title=f"dronecine sweep — crews of {result['drones']}, {len(result['clips'])} clips, "
                    f"seeds {result['seeds']}")
    for col in ("method", "settings", "cut", "edit", "best camera", "drone in programme / any %",
                "separation min (m)", "breaches", "Pareto (cut / edit)"):
        t.add_column(col, justify="left" if col in ("method", "settings") else "right")
    for r in result["rows"]:
        setting = " ".join(f"{k}={v:g}" if isinstance(v, float | int) else f"{k}={v}" for k, v in r["settings"].items())
        t.add_row(r["method"], setting, f"{r['cut_viewpoint_error_deg']:.1f}°", f"{r['edit_viewpoint_error_deg']:.1f}°",
                  f"{r['best_camera_viewpoint_error_deg']:.1f}°",
                  f"{100 * r['drone_in_view_program_fraction']:.1f} / {100 * r['drone_in_view_fraction']:.1f}",
                  f"{r['separation_min_m']:.2f}", f"{r['crew_breaches']} / {r['safety_breaches']}",
                  f"{'*' if r['pareto_cut_viewpoint_error_deg'] else ''} / "
                  f"{'*' if r['pareto_edit_viewpoint_error_deg'] else ''}")
    console.print(t)


def print_stress(result: dict) -> None:
    """Violations by kind, with the seeds that reproduce them (``--replay SEED``)."""
    from dronecine.settings import describe

    changed = result.get("settings") or {}
    guard = "; " + describe(changed) if changed else ""
    takes = result.get("takes") or {}
    two = (" — takes of two: " + ", ".join(f"{n} {k}" for k, n in takes.items())) if takes else ""
    crew = f", crews of {result['drones']}" if result.get("drones", 1) > 1 else ""
    t = Table(title=f"dronecine stress — {result['episodes']} episodes, {result['vehicle']}{crew}, "
                    f"seed {result['seed']}{guard}{two}")
    for col in ("invariant", "violations", "episode seeds (first 5)"):
        t.add_column(col, justify="left" if col != "violations" else "right")
    for kind, seeds in result["violations"].items():
        t.add_row(kind, f"[bold red]{len(seeds)}[/bold red]" if seeds else "0", " ".join(str(s) for s in seeds[:5]))
    console.print(t)
    cases = result["cases"]
    if cases:
        worst = min(cases, key=lambda r: r["clearance_min_m"])
        console.print(f"minimum true clearance{' to anyone' if takes else ''} {worst['clearance_min_m']:.2f} m "
                      f"(episode seed {worst['seed']}, "
                      f"{worst['clip_name']}, {worst['method']}, wind {worst['wind_mps']:.1f} m/s, drift "
                      f"{worst['drift_sigma_m']:.2f} m); longest loss of the subject "
                      f"{max(r['longest_loss_s'] for r in cases):.2f} s")
        console.print(f"the guard's last resort moved a setpoint out in {result['projected_episodes']} episode(s), "
                      f"by at most {100 * result['projected_max_m']:.1f} cm")
        if crew:
            console.print(f"minimum separation between drones by truth {result['separation_min_m']:.2f} m")


def _num(v: float | None, spec: str) -> str:
    return "—" if v is None else format(v, spec)


@contextlib.contextmanager
def flight_status() -> Iterator[Callable[[dict], None]]:
    """A live flight's status: every event as a line on stderr; on a terminal also one status line
    (phase, mode, link, stream, subject distance, setpoints), refreshed twice a second."""
    from rich.live import Live
    from rich.text import Text

    live = Live(Text(""), console=err_console, refresh_per_second=4, transient=True) if err_console.is_terminal \
        else None

    def update(s: dict) -> None:
        if "event" in s:
            err_console.print(f"[{s['t']:8.2f} s] {s['event']}", highlight=False, markup=False, soft_wrap=True)
            return
        if live is None:
            return
        f = s["frames"]
        bad = sum(v for k, v in f.items() if k != "accepted")
        d = s["subject_distance_m"]
        live.update(Text(f"{s['phase']:8s} mode {s['mode']}{' armed' if s['armed'] else ''} | link "
                         f"{s['link_age_s']:.1f} s | frames {f['accepted']} ok, {bad} bad | subject "
                         f"{'—' if d is None else f'{d:.2f} m'} | setpoints {s['setpoints']}"
                         + (f", {s['clamped']} clamped" if s["clamped"] else "")))

    if live is None:
        yield update
        return
    with live:
        yield update


def print_flight(result) -> None:
    """What a live flight did (``dronecine fly``)."""
    frames = result.frames
    bad = {k: v for k, v in frames.items() if k != "accepted" and v}
    console.print(f"flight ended: {result.end_reason}")
    console.print(f"setpoints sent: {result.setpoints}; skeleton frames: {frames.get('accepted', 0)} accepted"
                  + (", dropped " + ", ".join(f"{v} {k}" for k, v in bad.items()) if bad else ""))
    if result.log is not None:
        console.print(f"wrote {result.log} (dronecine review {Path(result.log).parent})")


def print_summary(summary: dict, out: str) -> None:
    t = Table(title=f"{summary['clip']} — method {summary['method']}")
    t.add_column("metric")
    t.add_column("value", justify="right")
    for k, v in summary.items():
        if k in ("clip", "method", "events"):
            continue
        if isinstance(v, dict):
            v = ", ".join(f"{a} {b:.4g}" if isinstance(b, float) else f"{a} {b}" for a, b in v.items())
        t.add_row(k, "—" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v)))
    console.print(t)
    names = sorted(p.name for p in Path(out).iterdir() if p.suffix in (".html", ".json", ".csv", ".png", ".mp4"))
    console.print(f"wrote {out}/: {', '.join(names)}")


def print_motion_info(motion, other=None) -> None:
    """``dronecine info``: the facts a user checks first about a motion file."""
    import numpy as np

    from dronecine.skeleton import JOINT_INDEX, JOINT_NAMES, SEGMENTS, segment_lengths

    j = motion.joints
    feet = j[:, [JOINT_INDEX["foot_left"], JOINT_INDEX["foot_right"]], 2].min(axis=1)
    t = Table(title=f"{motion.name} ({motion.source})")
    t.add_column("fact")
    t.add_column("value", justify="right")
    dt = np.diff(motion.t)
    t.add_row("frames", str(motion.n_frames))
    t.add_row("duration (s)", f"{motion.duration:.3f}")
    t.add_row("frame rate (Hz)", f"{motion.fps:.2f}" + (" (uniform)" if np.allclose(dt, dt[0]) else " (uneven)"))
    t.add_row("feet to head, median (m)", f"{np.median(j[:, JOINT_INDEX['head'], 2] - feet):.3f}")
    t.add_row("lower foot height: min / 10th pct / median (m)",
              f"{feet.min():.3f} / {np.percentile(feet, 10):.3f} / {np.median(feet):.3f}")
    for note in motion.notes[:10]:
        t.add_row("note", note)
    if len(motion.notes) > 10:
        t.add_row("note", f"... and {len(motion.notes) - 10} more")
    console.print(t)
    seg = segment_lengths(j)
    s = Table(title="segment lengths over the clip")
    for col in ("segment", "mean (m)", "std (cm)"):
        s.add_column(col, justify="right" if col != "segment" else "left")
    for (a, b), mean, std in zip(SEGMENTS, seg.mean(axis=0), seg.std(axis=0), strict=True):
        s.add_row(f"{a} - {b}", f"{mean:.3f}", f"{100 * std:.1f}")
    console.print(s)
    if other is not None:
        n = min(motion.n_frames, other.n_frames)
        d = np.linalg.norm(motion.joints[:n] - other.joints[:n], axis=2)
        c = Table(title=f"distance to {other.name} ({other.source}), {n} frames")
        for col in ("joint", "min (cm)", "mean (cm)", "max (cm)"):
            c.add_column(col, justify="right" if col != "joint" else "left")
        for k, name in enumerate(JOINT_NAMES):
            c.add_row(name, f"{100 * d[:, k].min():.2f}", f"{100 * d[:, k].mean():.2f}", f"{100 * d[:, k].max():.2f}")
        console.print(c)


def print_identified(model: dict) -> None:
    """``dronecine identify``'s fit (a model file's contents): the loops' parameters and how near
    the model's replay comes to the flight."""
    t = Table(title="identified closed loop")
    for col in ("loop", "kp (1/s)", "kv (1/s) / rate ff", "tau (s)", "limits"):
        t.add_column(col, justify="right")
    xy, z, y = model["xy"], model["z"], model["yaw"]
    t.add_row("horizontal", f"{xy['kp']:.2f}", f"{xy['kv']:.2f}", f"{xy['tau_s']:.3f}",
              f"{xy['accel_max']:.1f} m/s², {xy['speed_max']:.0f} m/s")
    t.add_row("vertical", f"{z['kp']:.2f}", f"{z['kv']:.2f}", f"{z['tau_s']:.3f}",
              f"{z['accel_max']:.1f} m/s², {z['speed_max']:.1f} m/s")
    t.add_row("heading", f"{y['kp']:.2f}", f"{y['ff']:.2f}", f"{y['tau_s']:.3f}",
              f"{math.degrees(y['rate_max']):.0f}°/s")
    console.print(t)
    fit = model.get("source", {}).get("fit", {})
    if fit:
        console.print(f"delay {model['delay_s'] * 1000:.0f} ms; the model's replay against the flight: position "
                      f"{fit['position_rms_m']:.3f} m RMS, heading {fit['yaw_rms_deg']:.2f}° RMS")
