"""Every setting reachable from every command, one way: ``--set SECTION.NAME=VALUE`` and
``--config FILE.toml``.

A setting is a field of one of the configuration dataclasses (:mod:`dronecine.config`), named by
its section: ``safety.safe_distance``, ``airframe.max_speed_xy``, ``planner.period`` (a field of
the method's own config, ``planners/*.py``), ``wind.mean_speed`` (simulation only), and so on —
:data:`SECTIONS` lists them. A configuration file holds the same names as TOML tables::

    [safety]
    safe_distance = 3.0

    [planner]
    period = 0.25

Values are read with TOML's rules in both places (``--set planner.period=0.25`` is the number
0.25, ``--set framing.enabled=false`` the boolean), then converted to the field's type and
checked against the field's range by the dataclass itself. Every fault is one line naming the
setting, the value and what is allowed (:class:`~dronecine.errors.OptionError`); nothing is
flown or written before the settings are all good. File settings come first, ``--set`` ones
override them in the order given. ``sweep --grid`` and ``stress --safety`` go through the same
parser.

Sections split what any flight needs from what only a simulation needs (:data:`SIMULATION_ONLY`):
a live flight refuses wind, and its log carries none.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dronecine.config import SIMULATION_ONLY_FIELDS, EpisodeConfig
from dronecine.errors import OptionError

Settings = dict[str, Any]  # "section.name" -> value, in the order they were given


@dataclass(frozen=True)
class Section:
    """Where a section's dataclass sits in an :class:`EpisodeConfig`."""

    get: Callable[[EpisodeConfig], Any]
    put: Callable[[EpisodeConfig, Any], EpisodeConfig]
    simulation_only: bool = False
    help: str = ""


def _field(name: str, help: str = "") -> Section:
    """The section of EpisodeConfig's field ``name`` (simulation only where config says so)."""
    return Section(lambda cfg: getattr(cfg, name), lambda cfg, v: replace(cfg, **{name: v}),
                   name in SIMULATION_ONLY_FIELDS, help)


def _disturbance(name: str, help: str) -> Section:
    return Section(lambda cfg: getattr(cfg.disturbances, name),
                   lambda cfg, v: replace(cfg, disturbances=replace(cfg.disturbances, **{name: v})),
                   "disturbances" in SIMULATION_ONLY_FIELDS, help)


SECTIONS: dict[str, Section] = {
    "safety": _field("safety", help="the keep-out round every performer (spec section 5)"),
    "airframe": _field("airframe", help="what the airframe may be asked to do"),
    "gimbal": _field("gimbal", help="the pitch gimbal's range and rate"),
    "circle": _field("circle", help="the viewing circle: radius, height"),
    "intrinsics": _field("intrinsics", help="the camera's image size and field of view"),
    "quality": _field("quality", help="the metric's still/moving rule (spec section 3)"),
    "framing": _field("framing", help="the screen PID (paper Sec. III-C)"),
    "relative": _field("relative", help="the camera's relative measurement and its fusion"),
    "subject_sensor": _field("subject_sensor", help="how the simulated sensor delivers the skeleton"),
    "edit": _field("edit", help="a crew's live cut and offline edit: the shortest shot"),
    "wind": _disturbance("wind", "the simulated wind"),
    "estimate": _disturbance("estimate", "the simulated navigation-estimate error"),
}
# the method's own settings: EpisodeConfig.planner_options, checked against the method's config
# dataclass when the planner is built (dronecine.compose)
PLANNER = "planner"
# EpisodeConfig's own scalar fields a user may set, as section "episode"
EPISODE_FIELDS: dict[str, bool] = {  # name -> simulation only (config.SIMULATION_ONLY_FIELDS says which)
    name: name in SIMULATION_ONLY_FIELDS
    for name in ("seed", "subject_filter_hz", "subject", "camera_rate", "sim_dt", "detection_dropout")
}
EPISODE = "episode"
SIMULATION_ONLY: tuple[str, ...] = (*(n for n, s in SECTIONS.items() if s.simulation_only),
                                    *(f"{EPISODE}.{n}" for n, sim in EPISODE_FIELDS.items() if sim))


def known_sections() -> tuple[str, ...]:
    return (*SECTIONS, PLANNER, EPISODE)


# -- reading ---------------------------------------------------------------------------------
def parse_value(text: str) -> Any:
    """A value as TOML reads it (``3``, ``0.25``, ``true``, ``"x"``, ``[1, 2]``); a bare word that is
    not TOML (``land``) is that string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return float(text)  # what TOML spells otherwise: .5, 5., inf is spelt inf there too
    except ValueError:
        return text


def parse_assignment(item: str, flag: str = "--set") -> tuple[str, Any]:
    """``"safety.safe_distance=3"`` -> ``("safety.safe_distance", 3)``."""
    name, sep, text = item.partition("=")
    name = name.strip()
    section, dot, field = name.partition(".")
    if not sep or not dot or not section.isidentifier() or not field.isidentifier() or not text.strip():
        raise OptionError(f"{flag}: expected SECTION.NAME=VALUE (sections: {', '.join(known_sections())}), "
                          f"got {item!r}")
    return name, parse_value(text.strip())


def read_config_file(path: str | Path) -> Settings:
    """A TOML file of ``[section]`` tables -> flat settings."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise OptionError(f"--config {path}: cannot read it ({exc.strerror or type(exc).__name__})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise OptionError(f"--config {path}: not valid TOML ({exc})") from None
    out: Settings = {}
    for section, table in data.items():
        if not isinstance(table, dict):
            raise OptionError(f"--config {path}: {section} = {table!r} is outside a [section] table")
        for name, value in table.items():
            if isinstance(value, dict):
                raise OptionError(f"--config {path}: [{section}.{name}] is a table; settings are SECTION.NAME = V")
            out[f"{section}.{name}"] = value
    return out


def collect(config_file: str | Path | None = None, assignments: Iterable[str] = (), flag: str = "--set",
            sources: dict[str, str] | None = None, section: str | None = None) -> Settings:
    """The file's settings, then each ``--set`` over them. ``sources``, if given, receives where
    each came from (``--config FILE`` or ``--set NAME=V``), for the CLI's error lines. With
    ``section`` the assignments are ``NAME=V`` of that section (``stress --safety``)."""
    out: Settings = read_config_file(config_file) if config_file is not None else {}
    if sources is not None:
        sources.update({k: f"--config {config_file}" for k in out})
    for item in assignments:
        if section is not None and "=" in item and "." not in item.partition("=")[0]:
            name, value = parse_assignment(f"{section}.{item}", flag)
        else:
            name, value = parse_assignment(item, flag)
        out.pop(name, None)  # the later one counts, in its own place in the order
        out[name] = value
        if sources is not None:
            sources[name] = f"{flag} {item}"
    return out


# -- applying --------------------------------------------------------------------------------
def _convert(where: str, value: Any, kind: Any) -> Any:
    """``value`` as the field's type ``kind`` (a one-line error otherwise)."""
    origin = typing.get_origin(kind)
    args = typing.get_args(kind)
    if origin in (typing.Union, types.UnionType):
        if value is None or (isinstance(value, str) and value.lower() == "none"):
            if type(None) in args:
                return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _convert(where, value, inner[0])
    if origin is typing.Literal:
        if value not in args:
            raise OptionError(f"{where}: expected one of {', '.join(map(str, args))}, got {value!r}")
        return value
    if kind is bool:
        if isinstance(value, bool):
            return value
        raise OptionError(f"{where}: expected true or false, got {value!r}")
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int | float) or not float(value).is_integer():
            raise OptionError(f"{where}: expected a whole number, got {value!r}")
        return int(value)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise OptionError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise OptionError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise OptionError(f"{where}: expected a word, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise OptionError(f"{where}: expected {len(args)} values [a, b, ...], got {value!r}")
        return tuple(_convert(where, v, a) for v, a in zip(value, args, strict=True))
    raise OptionError(f"{where}: cannot be set from the command line")


def set_fields(obj: Any, section: str, values: Mapping[str, Any], owner: str | None = None) -> Any:
    """``obj`` (a frozen dataclass) with ``values`` converted to their fields' types; the dataclass's
    own range checks run (a one-line error names the setting). ``owner`` names whose settings they
    are in the message (default: the section)."""
    if not values:
        return obj
    hints = typing.get_type_hints(type(obj))
    fields = {f.name for f in dataclasses.fields(obj)}
    converted = {}
    for name, value in values.items():
        if name not in fields:
            raise OptionError(f"{section}.{name} is not a setting of {owner or section} "
                              f"(known: {', '.join(sorted(fields)) or 'none'})")
        converted[name] = _convert(f"{section}.{name}", value, hints[name])
    try:
        return replace(obj, **converted)
    except (TypeError, ValueError) as exc:
        raise OptionError(str(exc) if section in str(exc) else f"{section}: {exc}") from None


def grouped(settings: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for key, value in settings.items():
        section, _, name = key.partition(".")
        out.setdefault(section, {})[name] = value
    return out


def with_source(sources: Mapping[str, str] | None, settings: Mapping[str, Any], call: Callable[[], Any]) -> Any:
    """``call()``, its one-line error prefixed with where the setting it names came from."""
    try:
        return call()
    except OptionError as exc:
        text = str(exc)
        named = [k for k in settings if text.startswith(k) or f" {k}" in text or text.startswith(k.partition(".")[0])]
        if sources and named and named[0] in sources:
            raise OptionError(f"{sources[named[0]]}: {text}") from None
        raise


def apply_settings(cfg: EpisodeConfig, settings: Mapping[str, Any], simulation: bool = True,
                   extra: Iterable[str] = (), sources: Mapping[str, str] | None = None) -> EpisodeConfig:
    """``cfg`` with ``settings``; ``simulation=False`` (a live flight) refuses the simulation's own
    settings. Sections named in ``extra`` belong to the caller (``flight``) and are skipped here.
    ``sources`` (from :func:`collect`) puts the flag that gave a bad setting before its error."""
    return with_source(sources, settings, lambda: _apply(cfg, settings, simulation, tuple(extra)))


def _apply(cfg: EpisodeConfig, settings: Mapping[str, Any], simulation: bool, extra: tuple[str, ...]) -> EpisodeConfig:
    for section, values in grouped(settings).items():
        if section in extra:
            continue
        if section == PLANNER:
            cfg = replace(cfg, planner_options={**cfg.planner_options, **values})
            continue
        if section == EPISODE:
            for name in values:
                if name not in EPISODE_FIELDS:
                    raise OptionError(f"episode.{name} is not a setting (known in episode: "
                                      f"{', '.join(EPISODE_FIELDS)})")
                if not simulation and EPISODE_FIELDS[name]:
                    raise OptionError(f"episode.{name} is a simulation setting; a live flight has no use for it")
            cfg = set_fields(cfg, EPISODE, values)
            continue
        if section not in SECTIONS:
            raise OptionError(f"{section}.{next(iter(values))}: unknown section {section!r} "
                              f"(known: {', '.join((*known_sections(), *extra))})")
        spec = SECTIONS[section]
        if not simulation and spec.simulation_only:
            raise OptionError(f"{section}.{next(iter(values))} is a simulation setting; a live flight has no use "
                              "for it")
        cfg = spec.put(cfg, set_fields(spec.get(cfg), section, values))
    return cfg


def describe(settings: Mapping[str, Any]) -> str:
    """``safety.safe_distance=3, planner.period=0.25`` (for titles and messages)."""
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in settings.items())


__all__ = ["EPISODE", "EPISODE_FIELDS", "PLANNER", "SECTIONS", "SIMULATION_ONLY", "Section", "Settings",
           "apply_settings", "collect", "describe", "grouped", "known_sections", "parse_assignment", "parse_value",
           "read_config_file", "set_fields", "with_source"]
