"""``--executor dask`` against a distributed.LocalCluster (skipped without dask[distributed])."""

from __future__ import annotations

import pytest

from fps_qp.cli import main
from fps_qp.harness.records import read_runs_csv

distributed = pytest.importorskip("distributed")


def test_compare_on_a_local_dask_cluster(smoke_spec, workdir, capsys):
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        code = main(["compare", str(smoke_spec), "--out", str(workdir / "out"), "--quiet", "--no-charts",
                     "--executor", "dask", "--scheduler", cluster.scheduler_address])
    assert code == 0, capsys.readouterr().err
    rows = read_runs_csv(workdir / "out" / "runs.csv")
    assert len(rows) == 6 and all(r["status"] == "reached" for r in rows)
    assert "(dask executor)" in (workdir / "out" / "summary.md").read_text()


def test_dask_without_scheduler_is_an_input_error(smoke_spec, workdir, capsys):
    assert main(["compare", str(smoke_spec), "--out", str(workdir / "out"), "--executor", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err
