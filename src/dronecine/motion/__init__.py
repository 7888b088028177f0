"""Motion sources: one reader per format, all producing the same :class:`~dronecine.skeleton.Motion`.

:func:`load_motion` picks the reader from the extension (and the content, for gzip), or from
``fmt``. Nothing in this package knows about drones.
"""

from __future__ import annotations

from pathlib import Path

from dronecine.errors import InputError
from dronecine.motion.checks import validate_motion
from dronecine.motion.io import check_readable
from dronecine.skeleton import Motion

FORMATS: tuple[str, ...] = ("amc", "csv", "npz")
_SUFFIX_FORMAT = {".amc": "amc", ".csv": "csv", ".npz": "npz"}


def detect_format(path: str | Path) -> str:
    name = Path(path).name.lower()
    if name.endswith(".gz"):
        name = name[:-3]
    fmt = _SUFFIX_FORMAT.get(Path(name).suffix)
    if fmt is None:
        raise InputError(path, f"unknown motion format {Path(name).suffix or '(no extension)'!r}; "
                               f"known: {', '.join('.' + f for f in FORMATS)} (or give --format)")
    return fmt


def load_motion(path: str | Path, fmt: str | None = None, skeleton: str | Path | None = None) -> Motion:
    """Read any supported motion file into the normalized 13-joint motion.

    Args:
        path: the motion file (``.amc``, ``.csv``, ``.npz``; any of them may be gzip-compressed).
        fmt: force a format instead of guessing from the extension.
        skeleton: the ASF of an AMC file, when it is not ``<subject>.asf`` beside it.
    """
    check_readable(path)
    fmt = fmt or detect_format(path)
    if fmt not in FORMATS:
        raise InputError(path, f"unknown format {fmt!r}; known: {', '.join(FORMATS)}")
    if fmt == "amc":
        from dronecine.motion.acclaim import load_acclaim

        motion = load_acclaim(path, skeleton)
    elif fmt == "csv":
        from dronecine.motion.normalized import read_csv

        motion = read_csv(path)
    else:
        from dronecine.motion.normalized import read_npz

        motion = read_npz(path)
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
                raise InputError(p, "folder holds no motion files (.amc, .csv, .npz)")
            out.extend(found)
        else:
            check_readable(p)
            out.append(p)
    return out


def _is_motion(p: Path) -> bool:
    name = p.name.lower().removesuffix(".gz")
    return Path(name).suffix in _SUFFIX_FORMAT
