"""A PX4 SITL instance (SIH physics, headless) started and stopped by the process that needs it.

``../shared/px4`` (or ``--px4 DIR`` / ``DRONECINE_PX4``) holds PX4 v1.16 built for SITL; its
README gives the start command, the ports of instance ``N`` (the API link: PX4 listens on UDP
14580+N and sends to 14540+N, or to 14549 for N >= 10; a GCS link listens on 18570+N) and the machine-wide lock of an
instance (``/tmp/px4_lock-N``). :class:`Px4Sitl` picks an instance that no other process holds,
starts ``bin/px4`` in a fresh working folder (parameters from an earlier run never come back),
and stops it by the PID it started (SIGTERM, then SIGKILL), removing the folder. Nothing is left
behind, whatever ends the ``with`` block.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

from dronecine.errors import OptionError

API_LISTEN_PORT = 14580  # + instance: where PX4 listens on the API (offboard) link
GCS_LISTEN_PORT = 18570  # + instance: where PX4 listens for a ground station
LISTEN_PORTS = (API_LISTEN_PORT, GCS_LISTEN_PORT, 14280, 13030, 19450)  # + instance: every port PX4 binds
INSTANCES = range(10, 100)  # instance numbers tried (0-9 are left to people starting PX4 by hand)


def px4_dir(given: str | Path | None = None) -> Path:
    """The PX4 SITL folder: ``given``, else ``$DRONECINE_PX4``, else ``../shared/px4`` beside the
    checkout; an :class:`OptionError` names what was tried when none holds ``bin/px4``."""
    tried = []
    candidates = [given] if given is not None else [os.environ.get("DRONECINE_PX4"),
                                                    Path(__file__).resolve().parents[3].parent / "shared" / "px4",
                                                    Path.cwd().parent / "shared" / "px4"]
    for c in candidates:
        if not c:
            continue
        p = Path(c).expanduser().resolve()
        tried.append(str(p))
        if (p / "bin" / "px4").is_file() and (p / "etc").is_dir():
            return p
    where = ", ".join(tried) if tried else "nothing (give --px4 DIR or set DRONECINE_PX4)"
    raise OptionError(f"no PX4 SITL build (bin/px4 and etc/) found; tried {where}")


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


SIH_HOME = (47.397742, 8.545594, 488.0)  # SIH's default home (lat, lon in degrees; alt m)


def home_east_of(east_m: float, home: tuple[float, float, float] = SIH_HOME) -> tuple[float, float, float]:
    """A home ``east_m`` metres east of ``home`` on PX4's sphere (R = 6 371 000 m): SITL instances
    switched on apart, as a crew's drones are."""
    lat, lon, alt = home
    return lat, lon + math.degrees(east_m / (6_371_000.0 * math.cos(math.radians(lat)))), alt


def instance_free(n: int) -> bool:
    """No PX4 holds instance ``n``'s lock and its ports are free on this machine."""
    lock = Path(f"/tmp/px4_lock-{n}")
    if lock.exists():
        try:
            with open(lock, "a") as f:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                fcntl.flock(f, fcntl.LOCK_UN)
        except OSError:
            return False
    return all(_udp_free(p + n) for p in LISTEN_PORTS)


class Px4Sitl:
    """One SITL instance: ``with Px4Sitl(speed=2) as sitl: connect(sitl.api_url)``."""

    def __init__(self, root: str | Path | None = None, speed: float = 1.0, model: str = "sihsim_quadx",
                 params: dict[str, float | int] | None = None, home: tuple[float, float, float] | None = None,
                 keep_log: bool = False, instance: int | None = None) -> None:
        if not speed > 0:
            raise OptionError(f"--px4-speed must be positive, got {speed:g}")
        if instance is not None and not 0 <= instance <= 99:
            raise OptionError(f"--instance must be 0..99, got {instance}")
        self.requested = instance
        self.root = px4_dir(root)
        self.speed = speed
        self.model = model
        self.params = dict(params or {})
        self.home = home
        self.keep_log = keep_log
        self.proc: subprocess.Popen | None = None
        self.instance = -1
        self.workdir: Path | None = None

    @property
    def api_url(self) -> str:
        """The pymavlink URL of the API link. PX4 sends it to 14540+N only for N < 10 (above,
        every instance sends to 14549), but answers whoever writes to its listening port
        14580+N: so we write there, from a port of our own, and the link is ours alone."""
        return f"udpout:127.0.0.1:{API_LISTEN_PORT + self.instance}"

    @property
    def gcs_url(self) -> str:
        """A second client's URL: PX4's GCS link listens here."""
        return f"udpout:127.0.0.1:{GCS_LISTEN_PORT + self.instance}"

    def start(self) -> Px4Sitl:
        try:
            return self._start()
        except BaseException:  # an error or an interrupt while starting: stop what was started
            self.stop()
            raise

    def _start(self) -> Px4Sitl:
        if self.requested is not None:
            n = self.requested
            if not (instance_free(n) and self._launch(n)):
                raise OptionError(f"PX4 instance {n} is in use (its lock /tmp/px4_lock-{n} is held or a port of "
                                  f"{', '.join(str(p + n) for p in LISTEN_PORTS)} is taken)")
            return self
        start = int.from_bytes(os.urandom(2), "little") % len(INSTANCES)  # spread concurrent test runs
        for k in range(len(INSTANCES)):
            n = INSTANCES[(start + k) % len(INSTANCES)]
            if instance_free(n) and self._launch(n):
                return self
        raise OptionError(f"no free PX4 instance in {INSTANCES.start}..{INSTANCES.stop - 1} "
                          "(all locked or their ports in use)")

    def _bin(self) -> Path:
        """A ``bin`` folder whose ``px4-*`` module clients are symlinks to ``px4``, as PX4's rcS
        needs: the build's own when its links survived, else links made in the run's folder
        (a copy that flattened them into small text files naming ``px4`` still runs)."""
        src = self.root / "bin"
        probe = src / "px4-param"
        if probe.is_symlink() or os.access(probe, os.X_OK):
            return src
        assert self.workdir is not None
        links = self.workdir / "bin"
        links.mkdir()
        (links / "px4").symlink_to(src / "px4")
        for f in src.iterdir():
            if f.name.startswith("px4-"):
                (links / f.name).symlink_to(f if f.suffix == ".sh" else Path("px4"))
        return links

    def _launch(self, n: int) -> bool:
        self.workdir = Path(tempfile.mkdtemp(prefix=f"dronecine-px4-{n}-"))
        work = self.workdir / "run"
        work.mkdir()
        env = dict(os.environ, PX4_SIMULATOR="sihsim", PX4_SIM_MODEL=self.model,
                   PX4_SIM_SPEED_FACTOR=f"{self.speed:g}")
        if not self.keep_log:
            env["PX4_PARAM_SDLOG_MODE"] = "-1"
        if self.home is not None:
            env.update(PX4_HOME_LAT=f"{self.home[0]:.7f}", PX4_HOME_LON=f"{self.home[1]:.7f}",
                       PX4_HOME_ALT=f"{self.home[2]:.2f}")
        for name, value in self.params.items():
            env[f"PX4_PARAM_{name}"] = f"{value:g}" if isinstance(value, float) else str(value)
        log = open(self.workdir / "px4.log", "wb")
        cmd = [str(self._bin() / "px4"), "-d", "-i", str(n), "-w", str(work),
               "-s", "etc/init.d-posix/rcS", str(self.root / "etc")]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)
        log.close()
        self.instance = n
        # another run may have taken the instance between the check and the start: PX4 then exits
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self._cleanup()
                return False
            time.sleep(0.05)
        return True

    def log_tail(self, lines: int = 5) -> str:
        if self.workdir is None or not (self.workdir / "px4.log").exists():
            return ""
        text = (self.workdir / "px4.log").read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        """Stop the process we started (its whole session), then remove the working folder."""
        proc = self.proc
        if proc is not None and proc.poll() is None:
            for sig, wait in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, sig)
                try:
                    proc.wait(timeout=wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        self._cleanup()

    def _cleanup(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.proc = None
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)
            self.workdir = None

    def __enter__(self) -> Px4Sitl:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
