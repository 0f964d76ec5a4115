"""The local process pool and a real dask.distributed LocalCluster give identical tables."""

from __future__ import annotations

import pytest

from robosquad.sweep import DaskExecutor, load_sweep, make_batches, read_runs, run_sweep

pytestmark = pytest.mark.slow  # `make test-fast` leaves these out

D = "sensing.robot.distance_variance"
A = "sensing.robot.angle_variance"


def _sweep():
    base = {
        "schema_version": 1,
        "name": "grid4",
        "simulation": {"steps": 120},
        "robots": [
            {
                "id": 0,
                "pose": [0, 0, 0],
                "path": {
                    "mode": "speed-time",
                    "segments": [
                        {"speed": 0.3, "duration": 5},
                        {"speed": 0.3, "turn_rate": 10, "duration": 10},
                    ],
                },
            },
            {"id": 1, "pose": [0, -1, 0], "follow": [{"robot": 0, "distance": 1, "angle": -90}]},
            {"id": 2, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 3, "pose": [-1, -1, 0], "follow": [{"robot": 2, "distance": 1, "angle": -90}]},
        ],
    }
    return load_sweep(
        {
            "base": base,
            "grid": {D: [0.0, 0.02], A: [0.0, 0.02], "communication.enabled": [True, False]},
            "replicates": 3,
            "batch_size": 4,
            "base_seed": 11,
        }
    )


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    res = run_sweep(_sweep(), out, workers=2, executor="local")
    assert res.new == 24
    return read_runs(out)


def test_dask_local_cluster_equals_process_pool(tmp_path, local_table):
    res = run_sweep(_sweep(), tmp_path, workers=2, executor="dask", dask_processes=False)
    assert res.new == 24
    assert read_runs(tmp_path) == local_table


def test_inline_equals_process_pool(tmp_path, local_table):
    run_sweep(_sweep(), tmp_path, workers=1)
    assert read_runs(tmp_path) == local_table


def test_dask_executor_runs_every_batch_once():
    sw = _sweep()
    batches = make_batches(sw, workers=2)
    with DaskExecutor(workers=2, processes=False) as ex:
        got = list(ex.run(batches))
    ids = [r["run_id"] for _, rows in got for r in rows]
    assert sorted(ids) == sorted(r.run_id for r in sw.runs)


def test_dask_scheduler_address(tmp_path, local_table):
    """``--scheduler ADDRESS``: connect to a running cluster instead of starting one."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        res = run_sweep(_sweep(), tmp_path, executor="dask", scheduler=cluster.scheduler_address)
    assert res.new == 24
    assert read_runs(tmp_path) == local_table
