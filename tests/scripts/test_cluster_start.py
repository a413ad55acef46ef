"""A LocalCluster that cannot start is one line where it is first used (it starts in the background, issue 24)."""

import pytest

pytest.importorskip("distributed", reason="dask.distributed is not installed: pip install 'auvdepth[cluster]'")

from auvdepth.errors import InputError
from auvdepth.scripts.studies.robustness import dask_cluster
from auvdepth.scripts.studies.robustness.cluster import open_cluster


def test_a_start_that_fails_is_one_input_error_at_first_use(monkeypatch):
    def refuse(**kw):
        raise OSError("no free port")

    monkeypatch.setattr(dask_cluster, "LocalCluster", refuse)
    ex = open_cluster("local:2")                            # returns: the start goes on in its own thread
    with pytest.raises(InputError, match=r"--cluster local:2: cannot start or reach the Dask cluster \(no free port\)"):
        ex.chunk_runs(100, 64)
    ex.close()
