"""Bad input, measured: corrupted variants of real files of every format through the CLI.

Every variant must either load into a valid motion (and be written) or fail with one line that
names the file and the problem, exit status 2, no traceback, nothing written. The counts are
printed (``pytest -s``) and asserted: at least 200 variants per format.
"""

from __future__ import annotations

import gzip
import json
import shutil
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dronecine.cli import main
from dronecine.errors import InputError
from dronecine.motion import default_motion_path, load_motion
from dronecine.motion.normalized import write_motion

from .conftest import SHARED, need

VARIANTS = 200


EMBEDDED = default_motion_path()  # CMU 05_02 and its 05.asf ship in the package: no ../shared needed


def _short_amc(dst: Path) -> Path:
    lines = EMBEDDED.read_text().splitlines()
    start = [i for i, line in enumerate(lines) if line.strip() == "151"][0]  # 150 frames
    (dst / "05.asf").write_text((EMBEDDED.parent / "05.asf").read_text())
    p = dst / "05_02.amc"
    p.write_text("\n".join(lines[:start]) + "\n")
    return p


def _short_bvh(dst: Path) -> Path:
    lines = need(SHARED / "bvh" / "05_03.bvh").read_text().splitlines()
    k = lines.index("MOTION")
    out = lines[: k + 1] + ["Frames: 151", lines[k + 2]] + lines[k + 3: k + 3 + 151]
    p = dst / "05_03.bvh"
    p.write_text("\n".join(out) + "\n")
    return p


def _jsonl(dst: Path) -> Path:
    from .test_formats import _jsonl_from_csv

    return _jsonl_from_csv(need(SHARED / "kinect" / "Ges01_wavehand.csv"), dst / "wave.jsonl")


def _normalized(dst: Path, suffix: str) -> Path:
    m = load_motion(EMBEDDED)
    p = dst / ("norm" + suffix)
    write_motion(m, p)
    return p


BASES = {
    "amc": _short_amc,
    "bvh": _short_bvh,
    "c3d": lambda d: Path(shutil.copy(need(SHARED / "c3d" / "85_02.c3d"), d / "85_02.c3d")),
    "kinect": lambda d: Path(shutil.copy(need(SHARED / "kinect" / "Ges01_wavehand.csv"), d / "wave.csv")),
    "jsonl": _jsonl,
    "csv": lambda d: _normalized(d, ".csv"),
    "npz": lambda d: _normalized(d, ".npz"),
}


def _variants(base: Path, rng: np.random.Generator, n: int) -> list[tuple[str, bytes, str]]:
    """``(kind, content, suffix)``: truncations, byte flips, garbage lines, NaN/inf, empty."""
    data = base.read_bytes()
    suffix = "".join(base.suffixes)
    half = gzip.compress(data[: len(data) // 2])
    out: list[tuple[str, bytes, str]] = [("empty", b"", suffix), ("gzip-of-truncated", half, suffix + ".gz")]
    text = base.suffix not in (".c3d", ".npz")
    kinds = ["truncate", "flip", "garbage", "nonfinite"] if text else ["truncate", "flip", "garbage"]
    while len(out) < n:
        kind = kinds[len(out) % len(kinds)]
        b = bytearray(data)
        if kind == "truncate":
            b = b[: int(rng.integers(0, len(b)))]
        elif kind == "flip":
            for _ in range(int(rng.integers(1, 40))):
                b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        elif kind == "garbage":
            pos = int(rng.integers(0, len(b)))
            junk = rng.choice([b"garbage here\n", b"\x00\xff\xfe\n", b"1 2 3 4 5 6 7 8 9\n", b",,,,\n", b"{]\n"])
            b[pos:pos] = junk * int(rng.integers(1, 4))
        else:
            lines = bytes(b).split(b"\n")
            for _ in range(int(rng.integers(1, 4))):
                k = int(rng.integers(0, len(lines)))
                words = lines[k].split(b",") if b"," in lines[k] else lines[k].split(b" ")
                if words:
                    words[int(rng.integers(0, len(words)))] = rng.choice([b"nan", b"inf", b"-inf", b"NaN"])
                lines[k] = (b"," if b"," in lines[k] else b" ").join(words)
            b = bytearray(b"\n".join(lines))
        out.append((kind, bytes(b), suffix))
    return out


@pytest.mark.parametrize("fmt", list(BASES))
def test_corrupted_files_fail_cleanly(fmt, tmp_path, capsys):
    base = BASES[fmt](tmp_path)
    rng = np.random.default_rng(zlib.crc32(fmt.encode()))
    counts = {"loaded": 0, "refused": 0}
    written: set[str] = set()
    variants = _variants(base, rng, VARIANTS)
    # a wrong extension and a directory
    other = {".amc": ".bvh", ".bvh": ".c3d", ".c3d": ".csv", ".csv": ".npz", ".npz": ".jsonl", ".jsonl": ".amc"}
    variants.append(("wrong-extension", base.read_bytes(), other[base.suffix]))
    for i, (kind, content, suffix) in enumerate(variants):
        path = base.with_name(f"{base.stem.split('.')[0]}{suffix}") if kind == "wrong-extension" else \
            tmp_path / f"v{i}_{kind}{suffix}"
        if fmt == "amc" and kind != "wrong-extension":
            path = tmp_path / f"05_{i:04d}{suffix}"  # finds 05.asf beside it
        path.write_bytes(content)
        out = tmp_path / "out" / f"{i}.npz"
        code = main(["convert", str(path), str(out)])
        stdout, err = capsys.readouterr()
        assert code in (0, 2), (kind, code, err)
        if code == 0:
            counts["loaded"] += 1
            written.add(out.name)
            m = load_motion(out)
            assert np.all(np.isfinite(m.joints)) and m.n_frames >= 2
        else:
            counts["refused"] += 1
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("dronecine: "), (kind, err)
            assert path.name in lines[0], (kind, lines[0])
            assert "Traceback" not in err
            assert not out.exists()
        path.unlink()
    d = tmp_path / "a_directory.amc"
    d.mkdir()
    assert main(["convert", str(d), str(tmp_path / "o.npz")]) == 2
    assert "is a directory" in capsys.readouterr().err
    total = counts["loaded"] + counts["refused"]
    print(f"\n{fmt}: {total + 1} corrupted variants: {counts['loaded']} loaded as valid motion, "
          f"{counts['refused'] + 1} refused with one line")
    assert total + 1 >= VARIANTS
    # nothing but the completed outputs: no temporary file of the atomic writer (``.N.XXXX.npz``) is left
    left = {p.name for p in (tmp_path / "out").iterdir()} if (tmp_path / "out").exists() else set()
    assert left == written


LINE = st.text(alphabet=st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=60)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(LINE, max_size=30), suffix=st.sampled_from([".amc", ".bvh", ".csv", ".jsonl"]))
def test_arbitrary_text_never_escapes_as_a_traceback(tmp_path, lines, suffix):
    p = tmp_path / f"05_99{suffix}"
    if suffix == ".amc" and not (tmp_path / "05.asf").exists():
        shutil.copy(EMBEDDED.parent / "05.asf", tmp_path / "05.asf")
    p.write_text("\n".join(lines), encoding="utf-8")
    try:
        m = load_motion(p)
    except InputError as exc:
        assert "\n" not in str(exc) and p.name in str(exc)
    else:
        assert np.all(np.isfinite(m.joints))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frames=st.lists(st.fixed_dictionaries({
    "t": st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3)),
    "joints": st.dictionaries(st.sampled_from(["Head", "SpineBase", "FootLeft", "Nope"]),
                              st.lists(st.floats(allow_nan=True), max_size=4), max_size=4),
}), max_size=8))
def test_arbitrary_json_frames(tmp_path, frames):
    p = tmp_path / "s.jsonl"
    p.write_text("\n".join(json.dumps(f) for f in frames))
    try:
        m = load_motion(p)
    except InputError as exc:
        assert "\n" not in str(exc)
    else:
        assert np.all(np.isfinite(m.joints))
