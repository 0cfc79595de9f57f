"""A campaign on a Dask cluster (``--scheduler``): the same results as the local pool, resumable
the same way, and loadable by pandas in one line."""

import json
from pathlib import Path

import pytest

from ctrlgen.cli import main

distributed = pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'ctrlgen[cluster]')")
pd = pytest.importorskip("pandas", reason="pandas not installed (pip install 'ctrlgen[cluster]')")

SHORT = Path(__file__).resolve().parent.parent / "examples" / "short_scenario.toml"  # 8 s, any plant

CAMPAIGN = f"""
name = "cluster"
controllers = ["pi", "zoh_lqg"]
words = ["float", 16]
scenarios = ["{SHORT}"]
chunk = 3
[plants]
count = 6
seed = 11
spread = {{k = 0.25, m2 = 0.2}}
"""


def _records(out):
    return sorted((json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()), key=lambda r: r["id"])


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        yield lc.scheduler_address


@pytest.mark.slow
@pytest.mark.xdist_group("campaign-cluster")
def test_a_cluster_gives_the_local_pools_results(tmp_path, cluster, capsys):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert main(["campaign", str(f), "--out", str(local), "--jobs", "2", "--quiet"]) == 0
    assert main(["campaign", str(f), "--out", str(remote), "--scheduler", cluster, "--quiet"]) == 0
    assert "on 2 processes" in capsys.readouterr().out  # the cluster's two worker threads
    # the nominal plant and 6 variants, x 2 controllers x 2 words
    assert _records(remote) == _records(local) and len(_records(local)) == 7 * 2 * 2
    assert (remote / "summary.json").read_text() == (local / "summary.json").read_text()
    # resumable: a folder with half its runs gets the other half from the cluster, and the same summary
    part = tmp_path / "part"
    assert main(["campaign", str(f), "--out", str(part), "--jobs", "1", "--quiet"]) == 0
    lines = (part / "results.jsonl").read_text().splitlines()
    (part / "results.jsonl").write_text("\n".join(lines[: len(lines) // 2]) + "\n")
    (part / "summary.json").unlink()
    assert main(["campaign", str(f), "--out", str(part), "--scheduler", cluster, "--quiet"]) == 0
    assert _records(part) == _records(local)
    frame = pd.read_json(local / "results.jsonl", lines=True)
    assert len(frame) == 28 and set(frame["controller"]) == {"pi", "zoh_lqg"}


@pytest.mark.slow  # the client tries for its 10 s timeout
def test_a_scheduler_that_is_not_there_is_one_line(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ctrlgen: error: --scheduler tcp://127.0.0.1:9: no Dask scheduler there") and "\n" not in err
    assert not (tmp_path / "o").exists()
