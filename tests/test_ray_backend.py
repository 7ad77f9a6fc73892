"""The Ray backend: the same metrics as a local run, surviving a killed worker, and a
clear error for an unreachable cluster. Needs the extra (pip install -e ".[ray]");
the tests start and stop their own local Ray instance."""

import csv
import os
import signal
import threading

import numpy as np
import pytest

ray = pytest.importorskip("ray")
# Under pytest-xdist (`-n auto --dist loadgroup`) one worker runs them all: one Ray instance at a time.
pytestmark = pytest.mark.xdist_group("ray")

from sensecpg_mj import cli  # noqa: E402
from sensecpg_mj.training import backends  # noqa: E402
from sensecpg_mj.task import task_spec  # noqa: E402
from sensecpg_mj.training.trainer import TrainSettings, train  # noqa: E402

SMALL = dict(episode_seconds=0.5, pairs=2, evaluate=False)


def _metrics(path):
    with open(path / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]


def test_an_unreachable_address_is_a_clear_error_without_a_hang(tmp_path, capsys, monkeypatch):
    with pytest.raises(ConnectionError, match="cannot reach a Ray cluster at 127.0.0.1:9"):
        backends.check_address("127.0.0.1:9", timeout=2.0)
    # no hang: the probe is one TCP connect that carries the timeout (not ray.init's retries)
    calls = []

    def refuse(addr, timeout=None):
        calls.append((addr, timeout))
        raise ConnectionRefusedError("refused")

    with monkeypatch.context() as m:
        m.setattr(backends.socket, "create_connection", refuse)
        with pytest.raises(ConnectionError, match=r"\[::1\]:6379"):
            backends.check_address("ray://[::1]:6379", timeout=2.0)
    assert calls == [(("::1", 6379), 2.0)]
    with pytest.raises(ValueError, match="HOST:PORT"):
        backends.check_address("nonsense")
    out = tmp_path / "run"
    assert (
        cli.main(
            [
                "train",
                "crawl-sense",
                "--epochs",
                "1",
                "--backend",
                "ray",
                "--address",
                "127.0.0.1:9",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 2
    )
    assert "cannot reach a Ray cluster" in capsys.readouterr().err
    assert not out.exists()  # nothing was written
    assert cli.main(["train", "crawl-sense", "--workers", "2", "--out", str(out), "--quiet"]) == 2
    assert "--backend ray" in capsys.readouterr().err


@pytest.mark.slow
def test_ray_init_keeps_the_sigterm_handler():
    """ray.init installs its own SIGTERM handler (a bare exit); ray_init puts back the
    one that was there, so `kill PID` still stops a Ray training like Ctrl-C."""
    assert not ray.is_initialized()

    def mine(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, mine)
    try:
        backends.ray_init(num_cpus=1)
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        ray.shutdown()
        signal.signal(signal.SIGTERM, old)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_a_ray_run_has_the_metrics_of_a_local_run(local_ray, tmp_path):
    local = train(
        TrainSettings("crawl-sense", epochs=3, out=str(tmp_path / "local"), threads=2, **SMALL), progress=False
    )
    on_ray = train(
        TrainSettings("crawl-sense", epochs=3, out=str(tmp_path / "ray"), backend="ray", workers=2, **SMALL),
        progress=False,
    )
    assert _metrics(local.path) == _metrics(on_ray.path) and len(_metrics(local.path)) == 3
    # and a Ray run resumed on the local backend continues it exactly
    mixed = train(
        TrainSettings("crawl-sense", epochs=5, out=str(tmp_path / "ray"), resume=True, threads=2, **SMALL),
        progress=False,
    )
    ref = train(TrainSettings("crawl-sense", epochs=5, out=str(tmp_path / "ref"), threads=1, **SMALL), progress=False)
    assert _metrics(mixed.path) == _metrics(ref.path)


@pytest.mark.slow
def test_a_worker_killed_mid_epoch_is_replaced_and_the_epoch_gives_the_same_rewards(local_ray):
    spec = task_spec("crawl", time_limit=30.0)
    thetas = np.random.default_rng(0).normal(scale=0.5, size=(8, 224))
    expected = backends.LocalBackend(spec, "sense", 8, threads=1).evaluate(thetas)
    backend = backends.RayBackend(spec, "sense", 8, workers=2)
    pid = ray.get(backend.actors[0].pid.remote())
    killed = threading.Event()
    killer = threading.Timer(0.3, lambda: (os.kill(pid, signal.SIGKILL), killed.set()))
    killer.start()
    got = backend.evaluate(thetas)
    assert killed.is_set(), "the worker must die while the epoch runs"
    killer.join()
    assert ray.get(backend.actors[0].pid.remote()) != pid  # a new worker process took the slice
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(backend.evaluate(thetas), expected)  # and the next epoch runs as before
    backend.close()


@pytest.mark.slow
def test_a_sweep_on_ray_gives_the_runs_of_a_local_sweep(local_ray, tmp_path, capsys):
    from sensecpg_mj.training.sweep import run_sweep, sweep_items

    items = sweep_items(["crawl-sense"], [0, 1], epochs=2)
    kw = dict(evaluate=False, progress=False, log=lambda s: None, episode_seconds=0.5, pairs=2)
    run_sweep(items, tmp_path / "local", threads=1, **kw)
    run_sweep(items, tmp_path / "ray", backend="ray", workers=1, **kw)
    for seed in (0, 1):
        a, b = (tmp_path / x / "crawl-sense" / f"seed{seed}" for x in ("local", "ray"))
        assert _metrics(a) == _metrics(b) and len(_metrics(a)) == 2
    assert _metrics(tmp_path / "local" / "crawl-sense" / "seed0") != _metrics(
        tmp_path / "local" / "crawl-sense" / "seed1"
    )
    # a finished sweep is only read
    assert (
        cli.main(
            [
                "sweep",
                "crawl-sense",
                "--seeds",
                "0-1",
                "--epochs",
                "2",
                "--out",
                str(tmp_path / "ray"),
                "--no-evaluate",
                "--quiet",
                "--episode-seconds",
                "0.5",
            ]
        )
        == 0
    )
    assert "2 runs, 2 already finished" in capsys.readouterr().out


@pytest.mark.slow
def test_the_scaling_measurements_and_the_projection(local_ray):
    from sensecpg_mj import scaling

    local = scaling.epoch_time("local", 1, population=4, seconds=0.5, repeat=1)
    on_ray = scaling.epoch_time("ray", 2, population=4, seconds=0.5, repeat=1)
    for r in (local, on_ray):
        # the same work on both backends: 4 whole episodes of 0.5 s (the local count is the rollout's own)
        assert r["simulated_s"] == pytest.approx(4 * 0.5) and len(r["epoch_s_all"]) == 1
        assert r["population"] == 4 and r["episode_s"] == 0.5
    tasks = {"rows": [{"task": t, "core_s_per_sim_s": 0.01} for t in scaling.TASK_NAMES]}
    pr = scaling.projection(tasks, efficiency=0.5, cores=64, seeds=10)
    # crawl-sense: 500 epochs x 20 episodes x 50 s x 0.01 core-s x 10 seeds
    crawl = next(r for r in pr["rows"] if r["preset"] == "crawl-sense")
    assert crawl["core_hours"] == pytest.approx(500 * 20 * 50 * 0.01 * 10 / 3600)
    assert next(r for r in pr["rows"] if r["preset"] == "crawl80-sense")["seeds"] == 1
    assert pr["wall_hours"] == pytest.approx(pr["core_hours"] / 32) and pr["projection"]


@pytest.mark.slow
def test_an_interrupted_sweep_on_ray_stops_its_running_runs(local_ray, tmp_path, monkeypatch):
    """Ctrl-C (here: one run's thread raising it) stops the other runs of a Ray sweep
    before their next epoch, with what they finished saved, instead of waiting for them."""
    from sensecpg_mj.training import trainer
    from sensecpg_mj.training.run import RunFolder
    from sensecpg_mj.training.sweep import run_sweep, sweep_items

    real = trainer.train
    started = threading.Event()

    def train_or_interrupt(s, **kw):
        if s.seed == 1:
            assert started.wait(600)  # generous: a loaded machine (parallel tests) starts Ray workers slowly
            raise KeyboardInterrupt
        return real(s, **kw)

    real_save = RunFolder.save_checkpoint

    def save(self, *a, **kw):
        real_save(self, *a, **kw)
        started.set()  # seed 0 has finished an epoch

    monkeypatch.setattr(trainer, "train", train_or_interrupt)
    monkeypatch.setattr(RunFolder, "save_checkpoint", save)
    items = sweep_items(["crawl-sense"], [0, 1], epochs=2000)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(
            items,
            tmp_path,
            backend="ray",
            workers=1,
            evaluate=False,
            progress=False,
            log=lambda s: None,
            episode_seconds=0.5,
            pairs=2,
        )
    done = RunFolder(tmp_path / "crawl-sense" / "seed0").load_checkpoint()["epoch"]
    assert 1 <= done < 2000
