"""Episodes on a Dask LocalCluster (loopback only): identical to the serial run, bit for bit,
even when a worker is killed in the middle of it."""

from __future__ import annotations

import os
import signal

import pytest

from dronecine.cluster import dask_client, parse_scheduler, run_tasks
from dronecine.config import EpisodeConfig
from dronecine.errors import OptionError
from dronecine.evaluate import _task, evaluate_motions
from dronecine.skeleton import Motion

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def clips(embedded_motion):
    m = embedded_motion
    n = int(3.0 * m.fps)
    return [Motion(t=m.t[k:k + n] - m.t[k], joints=m.joints[k:k + n], fps=m.fps, name=f"05_02@{k}")
            for k in (0, 360, 720)]


def test_scheduler_addresses():
    assert parse_scheduler("local") == ("local", 2, None)
    assert parse_scheduler("local:3") == ("local", 3, None)
    assert parse_scheduler("tcp://127.0.0.1:8786") == ("tcp", None, "tcp://127.0.0.1:8786")
    for bad in ("local:0", "lokal", "tcp://host", "tcp://h:99999", "http://h:1"):
        with pytest.raises(OptionError, match="--scheduler"):
            parse_scheduler(bad)


def test_an_unreachable_scheduler_is_one_line():
    with pytest.raises(OptionError, match="cannot reach the Dask scheduler"), dask_client("tcp://127.0.0.1:9"):
        pass


def test_no_jobs_start_no_cluster():
    from dronecine.evaluate import run_episodes

    assert run_episodes([], scheduler="tcp://127.0.0.1:9") == ([], None)  # not even a connection attempt


def test_a_warm_sweep_on_a_cluster(tmp_path, capsys):
    from dronecine.cli import main

    from .conftest import EMBEDDED

    args = ["sweep", str(EMBEDDED / "05_02.amc"), "--grid", "alpha=0.6", "--vehicle", "point-mass",
            "--scheduler", "local:1", "--out", str(tmp_path)]
    assert main(args) == 0 and main(args) == 0  # the second: every episode from the cache
    assert "1 of 1 episodes from the cache" in capsys.readouterr().out


def test_local_cluster_equals_serial(clips):
    cfg = EpisodeConfig(vehicle="point-mass")
    serial = evaluate_motions(clips, ["paper", "follow-me"], cfg, workers=1)
    dask = evaluate_motions(clips, ["paper", "follow-me"], cfg, scheduler="local:2")
    assert dask.pop("cluster")["tasks"] == 6
    assert dask == serial  # every metric of every clip, bit for bit


def test_a_killed_worker_is_replaced_and_the_result_is_complete(clips):
    cfg = EpisodeConfig(vehicle="point-mass")
    jobs = [(i, cfg) for i in range(len(clips)) for _ in range(4)]
    expected = [_task(clips[i], c) for i, c in jobs]
    killed: list[int] = []
    with dask_client("local:2") as client:
        pids = client.run(os.getpid)

        def kill_one(k: int, _result) -> None:
            if not killed:
                pid = next(iter(pids.values()))
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        results, report = run_tasks(client, _task, clips, jobs, kill_one)
    assert killed and report["workers_lost"]  # reported
    assert results == expected  # complete and identical


def test_an_existing_scheduler_by_its_address(clips):
    import distributed

    cfg = EpisodeConfig(vehicle="point-mass")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = evaluate_motions(clips[:1], ["fixed"], cfg, scheduler=cluster.scheduler_address)
    assert remote.pop("cluster")["workers"] == 1
    assert remote == evaluate_motions(clips[:1], ["fixed"], cfg)
