"""The data flows one way: no module imports a module above it.

Every ``import`` and ``from ... import`` of every module under ``src/dronecine`` is read from
its syntax tree (function-level imports included) and checked against the layers below. Within
a layer a module may import only from its own package (``planners.paper`` -> ``planners.base``),
so parts of one kind never reach into parts of another (a metric never imports a planner).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "dronecine"

# bottom first; a module is named by its path under dronecine/, a package by its folder
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors",),
    ("geometry", "files", "registry", "config", "auth", "jerk_limited"),
    ("settings",),
    ("skeleton", "camera.pinhole"),
    ("occlusion", "cast"),
    ("records",),
    ("live.flightlog", "plans", "motion", "viewpoint", "camera"),
    ("guidance",),
    ("metrics", "monitor", "planners", "vehicles", "safety", "relative", "live.mavlink", "live.mavlink_connection",
     "live.flavours", "live.signing", "live.px4_sitl", "live.supervisor",
     "subject_sensor"),
    ("separation", "editing"),
    ("director", "live.approach", "start_pose"),
    ("live.loop", "stage"),
    ("compose",),
    ("episode", "live"),
    ("sitl_episode",),
    ("loop_cost",),
    ("cluster",),
    ("evaluate", "output", "render", "report", "tracking", "identify"),
    ("film", "bench", "stress", "sweep", "stream", "rehearsal_check"),
    ("review",),
    ("cli", "__init__"),
    ("__main__",),
)
# the consumers of records: they read what an episode left, never the loop or its parts
RECORD_READERS = ("metrics", "editing", "output", "render", "report", "live.flightlog")
LOOP = ("planners", "guidance", "vehicles", "safety", "separation", "relative", "director", "stage", "episode",
        "live", "sitl_episode", "subject_sensor", "start_pose")


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" and len(rel.parts) > 1 else rel.parts
    return ".".join(parts)


def _unit(name: str) -> str:
    """The layer entry a module belongs to (its package, or itself)."""
    entries = {e for layer in LAYERS for e in layer}
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in entries:
            return ".".join(parts[:k])
    raise AssertionError(f"module dronecine.{name} is in no layer of tests/test_layers.py")


def _rank(unit: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if unit in layer)


def _package(unit: str) -> str:
    return unit.split(".")[0]


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.startswith("dronecine")]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dronecine") \
                and node.level == 0:
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(f"{path}:{node.lineno}: relative import; use dronecine.…")
    return out


MODULES = sorted(SRC.rglob("*.py"))


def test_every_module_is_in_a_layer():
    for path in MODULES:
        _unit(_module_name(path) or "__init__")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_imports_a_module_above_it(path):
    me = _unit(_module_name(path) or "__init__")
    for lineno, target in _imports(path):
        if target == "dronecine":
            assert me in ("cli", "__main__", "__init__"), f"{path}:{lineno}: imports the package root"
            continue
        other = _unit(target.removeprefix("dronecine."))
        where = f"{path.relative_to(SRC.parent)}:{lineno}: {me} imports {target}"
        assert _rank(other) <= _rank(me), f"{where}, which is above it"
        if _rank(other) == _rank(me) and other != me:
            assert _package(other) == _package(me), f"{where}, a part of another kind in the same layer"
        if _package(me) in RECORD_READERS or me in RECORD_READERS:
            assert _package(other) not in LOOP, f"{where}: results are read from records, never from the loop"


def test_the_layer_check_catches_an_upward_import(tmp_path):
    """The check itself: a metric importing a planner is refused."""
    me, other = _unit("metrics"), _unit("planners.paper")
    assert _rank(other) == _rank(me) and _package(other) != _package(me)
    assert _rank(_unit("episode")) > _rank(_unit("records"))


def _graph() -> dict[str, set[str]]:
    """Module -> the dronecine modules it imports (any import, TYPE_CHECKING ones too)."""
    names = {(_module_name(p) or "__init__"): p for p in MODULES}
    graph: dict[str, set[str]] = {m: set() for m in names}
    for m, path in names.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dronecine"):
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for target in targets:
                t = target.removeprefix("dronecine.") if target != "dronecine" else "__init__"
                if t in graph and t != m:
                    graph[m].add(t)
    return graph


def test_no_import_circle():
    """No module reaches itself through imports, not even through one made for type checking (a
    circle is two modules that are one: live/launch.py and live/world.py were, until issue 29)."""
    graph = _graph()
    for start in graph:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            assert m != start, f"dronecine.{start} imports itself through dronecine.{m}'s imports"
            if m not in seen:
                seen.add(m)
                todo += graph[m]


def test_no_module_is_over_500_lines():
    for path in MODULES:
        n = len(path.read_text(encoding="utf-8").splitlines())
        assert n <= 500, f"{path.relative_to(SRC.parent)} has {n} lines: a file does one job"


def test_the_stage_is_above_its_drones_and_the_drones_know_no_stage():
    """The stage/drone split: the stage (the clock, the performers, their sensor, the wind) holds
    the drones; a drone's parts — its vehicle, camera, Director, its guard against the others — never
    import the stage, and learn of the other drones only through their observations."""
    graph = _graph()
    assert _rank(_unit("stage")) > _rank(_unit("director")) > _rank(_unit("separation"))
    for part in ("director", "separation", "safety", "relative", "camera.sensor", "vehicles.base", "records"):
        assert "stage" not in graph[part] and "episode" not in graph[part], part
