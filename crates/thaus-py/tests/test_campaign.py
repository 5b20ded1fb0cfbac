"""Campaigns: threads and shards give the same episodes; shards run on a Dask cluster and
pooled by campaign_merge are the single-process campaign bit for bit; and the CLI agrees."""

import pickle

import numpy as np
import pytest

import thaus

RUNS, SEED, SHARDS = 8, 7, 4


@pytest.fixture(scope="module")
def scenario(scenarios):
    # S5-CL: the potential field, OLRHC and PCLRHC, so that planners run on the workers.
    return thaus.Scenario.load(scenarios / "s5_closed_loop.toml")


@pytest.fixture(scope="module")
def cheap(scenarios):
    return thaus.Scenario.load(scenarios / "s3_static_diver.toml")


@pytest.fixture(scope="module")
def whole(scenario):
    return thaus.campaign(scenario, RUNS, SEED, threads=2)


def equal_episodes(a, b):
    ea, eb = a.episodes, b.episodes
    assert list(ea) == list(eb)
    for k in ea:
        x, y = np.asarray(ea[k]), np.asarray(eb[k])
        assert x.dtype == y.dtype, k
        if x.dtype.kind == "f":
            # bit for bit: the same float64 bit patterns
            np.testing.assert_array_equal(x.view(np.uint64), y.view(np.uint64), err_msg=k)
        else:
            np.testing.assert_array_equal(x, y, err_msg=k)
    assert a.episodes_csv() == b.episodes_csv()


def run_shard(path, i):
    import thaus as t

    return t.campaign(path, RUNS, SEED, threads=1, shard=(i, SHARDS))


def test_campaign_on_a_dask_cluster_equals_one_process(scenario, whole):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        futures = client.map(run_shard, [scenario] * SHARDS, range(1, SHARDS + 1), pure=False)
        shards = client.gather(futures)
        workers = client.run(lambda: 1)
    assert len(workers) == 2
    assert [s.shard for s in shards] == [f"{i}/{SHARDS}" for i in range(1, SHARDS + 1)]
    merged = thaus.campaign_merge(shards)
    assert merged.controllers == ["potential_field", "olrhc", "pclrhc"]
    assert np.sum(merged.episodes["scp_iterations"]) > 0  # the planners ran on the workers
    equal_episodes(merged, whole)
    # Every statistic but the solve times (wall times, machine dependent).
    strip = lambda summary: {c: {k: v for k, v in d.items() if k != "solve_time_us"} for c, d in summary.items()}
    assert strip(merged.summary()) == strip(whole.summary())


def test_threads_do_not_change_the_episodes(scenario, whole):
    equal_episodes(thaus.campaign(scenario, RUNS, SEED, threads=1), whole)


def test_a_result_pickles_exactly(whole):
    equal_episodes(pickle.loads(pickle.dumps(whole)), whole)


def test_the_cli_writes_the_same_episodes(cli, scenario, whole, tmp_path):
    cli("campaign", scenario.path, "--runs", RUNS, "--seed", SEED, "--threads", 2, "--out", tmp_path / "c")
    assert (tmp_path / "c" / "episodes.csv").read_bytes() == whole.episodes_csv()


def test_merge_checks_the_shards(cheap):
    scenario = cheap
    a = thaus.campaign(scenario, 4, SEED, shard="1/2")
    b = thaus.campaign(scenario, 4, SEED, shard="2/2")
    other = thaus.campaign(scenario, 4, SEED + 1, shard="2/2")
    with pytest.raises(ValueError, match="missing --shard 2/2"):
        thaus.campaign_merge([a])
    with pytest.raises(ValueError, match="both shard 1/2"):
        thaus.campaign_merge([a, a])
    with pytest.raises(ValueError, match="--seed"):
        thaus.campaign_merge([a, other])
    with pytest.raises(TypeError, match=r"results\[1\]"):
        thaus.campaign_merge([a, "b"])
    equal_episodes(thaus.campaign_merge([b, a]), thaus.campaign(scenario, 4, SEED))
