"""Episodes on a Dask cluster (``--scheduler local[:N]`` or ``tcp://HOST:PORT``).

Dask distributed is an optional extra (``pip install 'dronecine[dask]'``): the serial and
process-pool paths do not need it. Clips travel to the workers as arrays (scattered once, not
paths the workers may not have); each episode is one task; results come back in job order, so a
cluster run is identical, bit for bit, to the serial run with the same seed. A worker that dies is
replaced by its nanny and its tasks rerun by the scheduler; the run reports which workers left.
"""

from __future__ import annotations

import contextlib
import logging
import re
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from dronecine.errors import OptionError

_SCHEDULER = re.compile(r"^(local(:(?P<n>[1-9][0-9]*))?|tcp://(?P<host>[^:/\s]+):(?P<port>[0-9]{1,5}))$")
CONNECT_TIMEOUT_S = 10


def parse_scheduler(text: str) -> tuple[str, int | None, str | None]:
    """``("local", N, None)`` or ``("tcp", None, address)``; a one-line error otherwise."""
    m = _SCHEDULER.match(text)
    if not m or (m.group("port") and not 0 < int(m.group("port")) < 65536):
        raise OptionError(f"--scheduler: expected local, local:N or tcp://HOST:PORT, got {text!r}")
    if text.startswith("local"):
        return "local", int(m.group("n") or 2), None
    return "tcp", None, text


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise OptionError("--scheduler needs Dask distributed: pip install 'dronecine[dask]'") from None
    return distributed


@contextlib.contextmanager
def dask_client(scheduler: str) -> Iterator[Any]:
    """A client of a LocalCluster on loopback (closed afterwards) or of an existing cluster."""
    distributed = _distributed()
    kind, n, address = parse_scheduler(scheduler)
    if kind == "local":
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                           dashboard_address=None, silence_logs=logging.ERROR)
        try:
            with distributed.Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise OptionError(f"--scheduler: cannot reach the Dask scheduler at {address} "
                          f"({type(exc).__name__}, {CONNECT_TIMEOUT_S} s)") from None
    with client:
        yield client


def run_tasks(client: Any, fn: Callable, shared: Sequence[Any], jobs: Sequence[tuple[int, Any]],
              on_done: Callable[[int, Any], None] | None = None) -> tuple[list[Any], dict]:
    """``fn(shared[i], arg)`` for every job ``(i, arg)``, on the cluster; results in job order and a
    report (tasks, workers at the start, workers that left during the run)."""
    distributed = _distributed()
    before = set(client.scheduler_info()["workers"])
    scattered = client.scatter(list(shared), broadcast=True)
    futures = [client.submit(fn, scattered[i], arg, pure=False, retries=2) for i, arg in jobs]
    index = {f.key: k for k, f in enumerate(futures)}
    results: list[Any] = [None] * len(futures)
    for fut in distributed.as_completed(futures):
        k = index[fut.key]
        results[k] = fut.result()
        if on_done:
            on_done(k, results[k])
    left = sorted(before - set(client.scheduler_info()["workers"]))
    return results, {"tasks": len(futures), "workers": len(before), "workers_lost": left}
