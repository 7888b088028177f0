"""Motion sources: one reader per format, all producing the same :class:`~dronecine.skeleton.Motion`.

:func:`load_motion` picks the reader from the extension (and the content, for gzip), or from
``fmt``. Nothing in this package knows about drones.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from dronecine.errors import InputError
from dronecine.motion.checks import validate_motion
from dronecine.motion.io import check_readable, read_bytes
from dronecine.registry import Registry
from dronecine.skeleton import Motion, Take, make_take

_SUFFIX_FORMAT = {".amc": "amc", ".bvh": "bvh", ".c3d": "c3d", ".jsonl": "jsonl", ".csv": "csv", ".npz": "npz"}


def _amc(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.acclaim import load_acclaim

    return load_acclaim(path, skeleton)


def _bvh(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.bvh import load_bvh

    return load_bvh(path, name_map=bvh_map)


def _c3d(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.c3d import load_c3d

    return load_c3d(path)


def _kinect(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.kinect import load_kinect_csv

    return load_kinect_csv(path)


def _jsonl(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.kinect import load_kinect_jsonl

    return load_kinect_jsonl(path)


def _csv(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.normalized import read_csv

    return read_csv(path)


def _npz(path: Path, skeleton: str | Path | None, bvh_map: str | dict[str, str]) -> Motion:
    from dronecine.motion.normalized import read_npz

    return read_npz(path)


Reader = Callable[[Path, "str | Path | None", "str | dict[str, str]"], Motion]
# ``--format`` choices: format name -> reader (path, ASF skeleton, BVH name map)
FORMATS: Registry[Reader] = Registry("format", {
    "amc": _amc, "bvh": _bvh, "c3d": _c3d, "kinect": _kinect, "jsonl": _jsonl, "csv": _csv, "npz": _npz,
})


def detect_format(path: str | Path) -> str:
    """The format by extension; a ``.csv`` is a normalized file if its header says so, else Kinect."""
    name = Path(path).name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    fmt = _SUFFIX_FORMAT.get(Path(name).suffix)
    if fmt is None:
        raise InputError(path, f"unknown motion format {Path(name).suffix or '(no extension)'!r}; known: "
                               f"{', '.join(sorted(set(_SUFFIX_FORMAT)))} (or give --format)")
    if fmt == "csv":
        head = read_bytes(path)[:64].lstrip()
        if head and not head.startswith(b"t,"):
            return "kinect"
    return fmt


def load_motion(path: str | Path, fmt: str | None = None, skeleton: str | Path | None = None,
                bvh_map: str | dict[str, str] = "cmu") -> Motion:
    """Read any supported motion file into the normalized 13-joint motion.

    Args:
        path: the motion file: CMU ``.amc`` (+ ASF), ``.bvh``, ``.c3d`` markers, Kinect v2 ``.csv``
            or ``.jsonl``, or the normalized ``.csv`` / ``.npz`` of ``convert``; any of them may be
            gzip-compressed.
        fmt: force a format (one of :data:`FORMATS`) instead of guessing from the file.
        skeleton: the ASF of an AMC file, when it is not ``<subject>.asf`` beside it.
        bvh_map: the BVH joint-name map (``"cmu"``, ``"mixamo"`` or a dict).
    """
    check_readable(path)
    fmt = fmt or detect_format(path)
    if fmt not in FORMATS:
        raise InputError(path, f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    if skeleton is not None and fmt != "amc":
        raise InputError(path, f"--skeleton applies to AMC files, not {fmt}")
    motion = FORMATS[fmt](Path(path), skeleton, bvh_map)
    return validate_motion(motion)


def default_motion_path() -> Path:
    """The embedded default clip (CMU 05_02, see ``dronecine/data/README.md``)."""
    return Path(__file__).resolve().parent.parent / "data" / "05_02.amc"


def find_motion_files(paths: list[str | Path]) -> list[Path]:
    """Every motion file under the given files and folders, sorted, ASF skeletons excluded."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.rglob("*") if f.is_file() and _is_motion(f))
            if not found:
                raise InputError(p, f"folder holds no motion files ({', '.join(sorted(_SUFFIX_FORMAT))})")
            out.extend(found)
        else:
            check_readable(p)
            out.append(p)
    return out


def _is_motion(p: Path) -> bool:
    name = p.name.lower().removesuffix(".gz")
    return Path(name).suffix in _SUFFIX_FORMAT


SCENES_FILE = "scenes.json"


def read_scenes(folder: str | Path) -> dict[str, list[Path]]:
    """A folder's ``scenes.json`` (evaluation spec section 9): take name -> its files, the lead
    first, as paths; {} without one. Malformed, or naming a file that is not there: one line."""
    import json

    f = Path(folder) / SCENES_FILE
    if not f.is_file():
        return {}
    try:
        data = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f, f"not a JSON object of take -> files ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or not all(isinstance(v, list) and v and all(isinstance(n, str) for n in v)
                                             for v in data.values()):
        raise InputError(f, 'expected {"TAKE": ["LEAD.amc", "PARTNER.amc", ...], ...}')
    scenes: dict[str, list[Path]] = {}
    for name, files in data.items():
        paths = [Path(folder) / n for n in files]
        for p in paths:
            if not p.is_file():
                raise InputError(f, f"take {name!r} names {p.name}, which is not in {Path(folder)}")
        scenes[str(name)] = paths
    return scenes


def find_takes(paths: list[str | Path]) -> list[tuple[str, list[Path]]]:
    """Every take under the given files and folders, as (name, files with the lead first): a
    folder's ``scenes.json`` groups its files; a file in no scene is a solo take."""
    takes: list[tuple[str, list[Path]]] = []
    for p in map(Path, paths):
        if not p.is_dir():
            takes.append((p.name.split(".")[0], find_motion_files([p])))
            continue
        scenes = read_scenes(p)
        grouped = {f.resolve() for files in scenes.values() for f in files}
        leads = {files[0].resolve(): (name, files) for name, files in scenes.items()}
        for f in find_motion_files([p]):
            r = f.resolve()
            if r in leads:
                takes.append(leads[r])
            elif r not in grouped:
                takes.append((f.name.split(".")[0], [f]))
    return takes


def read_take_file(path: str | Path, fmt: str | None = None) -> Take | None:
    """The take one file holds when it holds several performers (the normalized CSV/NPZ with a
    performer column or axis; a Kinect CSV with a body column and several bodies; a C3D file with
    several Vicon subject prefixes); None for a file of one performer."""
    check_readable(path)
    fmt = fmt or detect_format(path)
    if fmt in ("csv", "npz"):
        from dronecine.motion.normalized import read_normalized_take

        return read_normalized_take(path)
    bodies: list[Motion] = []
    if fmt == "kinect":
        from dronecine.motion.kinect import load_kinect_csv_bodies, read_kinect_csv

        if len(read_kinect_csv(path)) < 2:
            return None
        bodies = load_kinect_csv_bodies(path)
    elif fmt == "c3d":
        from dronecine.motion.c3d import load_c3d_subjects

        bodies = load_c3d_subjects(path)
    if len(bodies) < 2:
        return None
    try:
        return make_take([validate_motion(m) for m in bodies], Path(path).name.split(".")[0])
    except ValueError as exc:
        raise InputError(path, f"{exc}: the bodies are not one take") from None


def load_performance(paths: Sequence[str | Path], name: str | None = None, **options) -> Motion | Take:
    """What a user names as one take: a file of one performer is a Motion; a file that holds
    several (:func:`read_take_file`), or several files named together (the lead first), a Take."""
    if len(paths) == 1:
        take = read_take_file(paths[0], options.get("fmt"))
        return take if take is not None else load_motion(paths[0], **options)
    return load_take(paths, name, **options)


def load_take(paths: Sequence[str | Path], name: str | None = None, **options) -> Take:
    """The files of one take (the lead first) loaded and put on the lead's clock; ``options`` go
    to :func:`load_motion` for every file."""
    motions = [load_motion(p, **options) for p in paths]
    try:
        return make_take(motions, name)
    except ValueError as exc:
        raise InputError(paths[0], f"{exc}: the files named together are not one take") from None
