"""The grid on a real dask.distributed LocalCluster (2 workers) equals the local-pool result."""

from __future__ import annotations

import pytest

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.grid import run_grid
from trajopt.design.space import GridSpec, Sweep

distributed = pytest.importorskip("dask.distributed")

SPEC = GridSpec(l1=Sweep(0.12, 0.24, 0.04), l3=Sweep(0.20, 0.40, 0.05), k=Sweep(600, 1000, 400))


def test_dask_cluster_gives_the_local_file(tmp_path):
    protocol = JumpProtocol(gravity="mars")
    local = tmp_path / "local.csv"
    run_grid(SPEC, protocol, local, evaluator="energy-bound", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = tmp_path / "dask.csv"
        run = run_grid(
            SPEC, protocol, remote, evaluator="energy-bound", scheduler=cluster.scheduler_address,
            progress=False,
        )  # fmt: skip
        assert run.complete and run.evaluated == 40 and not run.errors
    assert remote.read_bytes() == local.read_bytes()
