"""Tolerance Monte-Carlo on a real Dask LocalCluster, and its ``montecarlo`` command.

Small sample counts only. Independent checks: every sample recomputed by the
``static`` command with the same errors, the positive homogeneity of the contact
problem (errors and torque scaled together leave the shares unchanged), equal
sharing without errors, the distribution of the drawn errors.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math

import numpy as np
import pytest

from planetary_twin import cli
from planetary_twin.model.config import load_config
from planetary_twin.model.lumped import build_model
from planetary_twin.studies import montecarlo as mc
from planetary_twin.studies.dask_map import Engine, EngineError

UM = 1e-6
TORQUES = (200.0, 1000.0)


def _run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def model():
    return build_model(load_config("case2"))


@pytest.fixture(scope="module")
def problem(model):
    return mc.Problem(model, TORQUES, mc.Tolerance("normal", 10 * UM, 30 * UM), seed=7)


@pytest.fixture(scope="module")
def engine1():
    with Engine(workers=1) as e:
        yield e


@pytest.fixture(scope="module")
def result1(problem, engine1):
    return mc.run(problem, 24, engine1, batch_size=5, progress=False)


def test_the_same_problem_mapped_again_gives_the_same_samples(problem, engine1, result1):
    # each map sends its arguments afresh: no reuse of a key being released
    for _ in range(3):
        again = mc.run(problem, 6, engine1, batch_size=2, progress=False)
        assert not again.failures
        assert np.array_equal(again.kgamma, result1.kgamma[:6])


def test_samples_match_the_static_command(capsys, result1):
    for i in (0, 11, 23):
        argv = ["static", "case2", "--torque", ",".join(f"{t:g}" for t in TORQUES), "--json"]
        for e in result1.errors_um(i):
            argv += ["--error", f"{e['planet']}:{e['radial_um']!r}:{e['tangential_um']!r}"]
        code, out, err = _run(capsys, *argv)
        assert code == 0, err
        rows = json.loads(out)["results"]
        for k, row in enumerate(rows):
            assert row["kgamma"] == pytest.approx(result1.kgamma[i, k], abs=1e-9)
            assert np.allclose(row["planet_share"], result1.planet_share[i, k], atol=1e-9)


def test_carrier_input_samples_match_the_static_command(capsys):
    # input_member: carrier; --torque is the carrier's in both commands
    model = build_model(load_config("nrel5mw_stage1"))
    p = mc.Problem(model, (1e6,), mc.Tolerance("uniform", 20 * UM, 60 * UM), seed=2)
    s = mc.run_sample(3, p)
    argv = ["static", "nrel5mw_stage1", "--torque", "1e6", "--json"]
    for j in range(model.n_planets):
        er, et = float(s["radial"][j] / UM), float(s["tangential"][j] / UM)
        argv += ["--error", f"{j + 1}:{er!r}:{et!r}"]
    code, out, err = _run(capsys, *argv)
    assert code == 0, err
    row = json.loads(out)["results"][0]
    assert row["sun_torque_nm"] < 1e6 / 2  # the carrier torque was mapped to the sun's
    assert row["kgamma"] == pytest.approx(s["kgamma"][0], abs=1e-9)
    assert s["kgamma"][0] > 1.0


def test_errors_and_torque_scaled_together_keep_the_shares(model):
    # the unilateral contact problem is positively homogeneous in (errors, torque)
    base = mc.Problem(model, (300.0,), mc.Tolerance("normal", 5 * UM, 25 * UM), seed=3)
    scaled = mc.Problem(model, (900.0,), mc.Tolerance("normal", 15 * UM, 75 * UM), seed=3)
    for i in range(4):
        a, b = mc.run_sample(i, base), mc.run_sample(i, scaled)
        assert np.allclose(3 * a["tangential"], b["tangential"], rtol=1e-14, atol=0)
        assert b["kgamma"][0] == pytest.approx(a["kgamma"][0], abs=1e-9)
        assert 1.0 < a["kgamma"][0] <= model.n_planets


def test_no_errors_share_equally(model):
    p = mc.Problem(model, (500.0,), mc.Tolerance("uniform", 0.0, 0.0), seed=1)
    for i in range(3):
        s = mc.run_sample(i, p)
        assert np.all(s["tangential"] == 0) and s["kgamma"][0] == pytest.approx(1.0, abs=1e-9)


def test_uniform_errors_fill_the_tolerance_band():
    tol = mc.Tolerance("uniform", 12 * UM, 40 * UM)
    draws = [mc.draw_errors(4, tol, 5, i) for i in range(500)]
    er = np.concatenate([d[0] for d in draws])
    et = np.concatenate([d[1] for d in draws])
    assert np.abs(er).max() <= 12 * UM and np.abs(et).max() <= 40 * UM
    assert np.abs(et).max() > 0.99 * 40 * UM  # the band is filled, not shrunk
    # uniform on [-a, a]: variance a²/3 (2000 draws: relative std. error ~ 2 %)
    assert et.var() == pytest.approx((40 * UM) ** 2 / 3, rel=0.08)
    assert abs(et.mean()) < 3 * 40 * UM / math.sqrt(3 * et.size)
    # the unit draws do not depend on the tolerance of the other direction
    other = mc.draw_errors(4, mc.Tolerance("uniform", 0.0, 40 * UM), 5, 9)
    assert np.array_equal(other[1], draws[9][1])


def test_normal_errors_have_the_given_sigma():
    tol = mc.Tolerance("normal", 0.0, 20 * UM)
    et = np.concatenate([mc.draw_errors(3, tol, 11, i)[1] for i in range(1000)])
    assert et.std() == pytest.approx(20 * UM, rel=0.05)
    # the normal quantiles ±1.645 σ hold 90 % of the draws (3000 draws: ± 1.6 %)
    inside = np.mean(np.abs(et) < 1.6449 * 20 * UM)
    assert inside == pytest.approx(0.90, abs=0.02)


def test_quantiles_and_exceedance_against_numpy(result1):
    q = result1.quantiles()
    for k, row in enumerate(q):
        v = result1.kgamma[:, k]
        assert row["samples"] == 24
        assert row["q50"] == pytest.approx(np.median(v), rel=1e-15)
        assert row["q5"] <= row["q50"] <= row["q95"] <= row["max"]
        assert row["min"] >= 1.0 and row["max"] <= 4.0
        assert row["mean"] == pytest.approx(v.mean(), rel=1e-15)
    # light load: a planet lags the others by its error, which counts more
    assert q[0]["q50"] > q[1]["q50"]
    ex = result1.exceedance([1.2])
    for k, row in enumerate(ex):
        count = sum(1 for v in result1.kgamma[:, k] if v > 1.2)
        assert row["count"] == count and row["probability"] == pytest.approx(count / 24)
    worst = result1.worst(3)[1]["samples"]
    assert worst[0]["kgamma"] == pytest.approx(result1.kgamma[:, 1].max())
    assert worst[0]["kgamma"] >= worst[1]["kgamma"] >= worst[2]["kgamma"]


def test_a_failing_sample_is_reported_and_the_others_complete(model, engine1):
    # σ = 2 mm: some planets move by more than a tooth (2843 µm), which the model refuses
    p = mc.Problem(model, (500.0,), mc.Tolerance("normal", 0.0, 2000 * UM), seed=2)
    r = mc.run(p, 12, engine1, batch_size=4, progress=False)
    bad = {f["index"] for f in r.failures}
    assert 0 < len(bad) < 12
    for f in r.failures:
        worst = max(abs(e["tangential_um"]) for e in f["errors_um"])
        assert worst > math.pi * 1810 / 2 and "larger than a tooth" in f["message"]
        expect = mc.draw_errors(4, p.tolerance, 2, f["index"])[1] / UM
        assert np.allclose([e["tangential_um"] for e in f["errors_um"]], expect)
    for i in set(range(12)) - bad:
        assert 1.0 < r.kgamma[i, 0] <= 4.0
    assert np.all(np.isnan(r.kgamma[sorted(bad), 0]))
    assert r.quantiles()[0]["samples"] == 12 - len(bad)


def test_dynamic_max_dlr_matches_simulate_on_the_config(model):
    from planetary_twin.model.config import load_config
    from planetary_twin.studies.load_sharing import PlanetError as ErrorSpec
    from planetary_twin.studies.load_sharing import error_variant
    from planetary_twin.studies.simulation import simulate

    dyn = mc.Dynamic(1000 * math.pi / 30, settle_periods=10, window_periods=5)
    p = mc.Problem(model, (500.0,), mc.Tolerance("normal", 0.0, 30 * UM), seed=4, dynamic=dyn)
    s = mc.run_sample(1, p)
    errs = [ErrorSpec(j + 1, 0.0, s["tangential"][j] / UM, "") for j in range(4)]
    other = build_model(error_variant(load_config("case2"), errs))
    ref = simulate(other, dyn.speed, 500.0, settle_periods=10, window_periods=5)
    assert s["max_dlr"][0] == pytest.approx(np.nanmax(ref.stats.max_dlr), rel=1e-9)
    assert s["max_dlr"][0] > 1.0


def test_life_under_a_duty_per_sample(model, tmp_path):
    from planetary_twin.life.duty_life import duty_life, read_duty
    from planetary_twin.model.config import load_config
    from planetary_twin.studies.load_sharing import PlanetError as ErrorSpec
    from planetary_twin.studies.load_sharing import error_variant

    duty = tmp_path / "duty.csv"
    duty.write_text("sun_torque_nm,sun_speed_rpm,hours\n8000,50,10\n4000,50,100\n")
    rows = tuple(read_duty(duty))
    metric = mc.DutyLifeMetric(rows)
    p = mc.Problem(model, (8000.0,), mc.Tolerance("normal", 0.0, 30 * UM), seed=0, metrics=metric)
    for i in range(2):
        s = mc.run_sample(i, p)
        # the same errors through the config path and the `life` computation
        errs = [ErrorSpec(j + 1, 0.0, s["tangential"][j] / UM, "") for j in range(4)]
        ref = duty_life(error_variant(load_config("case2"), errs), rows).gears()
        assert s["metrics"]["life_h_min"] == pytest.approx(min(g["life_h"] for g in ref), rel=1e-9)
        # unequal sharing costs life (S-N exponents > 1: Jensen), never gains it
        assert s["metrics"]["life_penalty_max"] >= 1.0
        assert s["kgamma"][0] > 1.0


def test_cli_on_two_workers_gives_the_samples_of_one_worker(capsys, tmp_path, result1):
    # result1: 1 worker, batches of 5; here 2 worker processes, batches of 3
    out_csv, png = tmp_path / "s.csv", tmp_path / "k.png"
    code, out, err = _run(
        capsys,
        "montecarlo",
        "case2",
        "--samples",
        "24",
        "--torque",
        "200,1000",
        "--radial-sigma-um",
        "10",
        "--tangential-sigma-um",
        "30",
        "--seed",
        "7",
        "--workers",
        "2",
        "--batch-size",
        "3",
        "--limit",
        "1.2",
        "--json",
        "--out",
        str(out_csv),
        "--plot",
        str(png),
    )
    assert code == 0, err
    d = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    assert d["engine"]["workers"] == 2 and d["engine"]["embedded"]
    assert d["engine"]["batches"] == 8 and result1.engine["batches"] == 5
    assert result1.engine["workers"] == 1 and d["n_failed"] == 0
    assert [s["index"] for s in d["samples"]] == list(range(24))
    # sample by sample, bit for bit: (seed, index) alone fixes a sample
    assert np.array_equal([s["kgamma"] for s in d["samples"]], result1.kgamma)
    tangential = [[e["tangential_um"] for e in s["errors_um"]] for s in d["samples"]]
    radial = [[e["radial_um"] for e in s["errors_um"]] for s in d["samples"]]
    assert np.array_equal(tangential, result1.tangential / UM)
    assert np.array_equal(radial, result1.radial / UM)
    e = d["samples"][5]["errors_um"][2]
    assert e["planet"] == 3 and e["tangential_um"] == result1.tangential[5, 2] / UM
    assert set(d["quantiles"][0]) >= {"torque_nm", "q5", "q50", "q95"}
    assert d["exceedance"][0]["limit"] == 1.2
    with out_csv.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 24 and float(rows[3]["kgamma_at_1000nm"]) == result1.kgamma[3, 1]
    assert png.stat().st_size > 10_000
    # never overwrite without --force
    code, _, err = _run(capsys, "montecarlo", "--torque", "500", "--out", str(out_csv))
    assert code == 2 and "--out" in err and "--force" in err


def test_cli_on_a_running_scheduler(capsys, engine1, result1):
    # a scheduler address, as `dask scheduler` prints it: here the embedded one's
    address = engine1.client.scheduler.address
    argv = ["montecarlo", "case2", "--samples", "6", "--torque", "200,1000", "--seed", "7"]
    argv += ["--radial-sigma-um", "10", "--tangential-sigma-um", "30", "--json"]
    code, out, err = _run(capsys, *argv, "--scheduler", address)
    assert code == 0, err
    d = json.loads(out)
    assert d["engine"]["scheduler"] == address and not d["engine"]["embedded"]
    assert np.array_equal([s["kgamma"] for s in d["samples"]], result1.kgamma[:6])


@pytest.mark.parametrize(
    ("argv", "key"),
    [
        (["--tangential-sigma-um", "-5"], "--tangential-sigma-um"),
        (["--radial-sigma-um", "-1"], "--radial-sigma-um"),
        (["--tangential-sigma-um", "5000"], "--tangential-sigma-um"),
        (["--samples", "0"], "--samples"),
        (["--samples", "1000001"], "--samples"),
        (["--torque", "-3"], "--torque"),
        (["--limit", "0.5"], "--limit"),
        (["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"], "--scheduler"),
        (["--scheduler", "localhost"], "--scheduler"),
        (["--out", "samples.txt"], "--out"),
    ],
)
def test_bad_arguments_are_one_line(capsys, argv, key):
    if "--torque" not in argv:
        argv = argv + ["--torque", "500"]
    code, out, err = _run(capsys, "montecarlo", "--samples", "4", *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}:"), err


def test_parquet_without_pyarrow_is_one_line(capsys, tmp_path):
    if importlib.util.find_spec("pyarrow") is not None:
        pytest.skip("pyarrow is installed")
    code, _, err = _run(
        capsys, "montecarlo", "--torque", "500", "--out", str(tmp_path / "s.parquet")
    )
    assert code == 2 and err.count("\n") == 1 and "pyarrow" in err and "--out" in err


def test_engine_refuses_bad_workers_and_unreachable_scheduler():
    with pytest.raises(EngineError, match="--workers"):
        Engine(workers=0)
    with pytest.raises(EngineError, match="cannot reach"):
        Engine(scheduler="tcp://127.0.0.1:9", timeout_s=1.0)


def test_ctrl_c_stops_the_workers_and_exits_130(tmp_path):
    """Ctrl-C in a terminal: SIGINT to the whole process group, the worker processes of
    the embedded cluster included. Exit 130, one line, no worker's KeyboardInterrupt
    traceback (each worker printed one), nothing left running."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import psutil

    argv = [sys.executable, "-m", "planetary_twin.cli", "montecarlo", "case2"]
    # two workers: with one, its traceback was not seen (the race is the scheduler's)
    argv += ["--samples", "1000000", "--torque", "500", "--workers", "2", "--json"]
    proc = subprocess.Popen(
        argv,
        cwd=tmp_path,
        env=dict(os.environ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        # SIGINT's default disposition: a run started in the background ignores SIGINT,
        # and a child inherits that (Python then installs no KeyboardInterrupt handler)
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        start_new_session=True,  # its own process group, as a shell's job
    )
    try:
        me = psutil.Process(proc.pid)
        deadline = time.monotonic() + 60
        children: list = []

        def alive(read):  # a child that just ended (a zombie until reaped) reads as None
            try:
                return read()
            except psutil.Error:
                return None

        def workers() -> list:
            return [c for c in children if "spawn_main" in " ".join(alive(c.cmdline) or [])]

        def busy() -> bool:  # the workers past their imports (~0.5 s of CPU idle), sampling
            w = workers()
            times = [alive(c.cpu_times) for c in w]
            return len(w) == 2 and all(t is not None and t.user > 1.5 for t in times)

        while time.monotonic() < deadline and not busy():
            time.sleep(0.2)
            children = me.children(recursive=True)
        assert busy(), "the cluster did not come up"
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and out == b""
    text = err.decode()
    assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
    assert text.strip().splitlines() == [
        "planetary-twin montecarlo: interrupted; the workers were stopped"
    ], text
    _, alive = psutil.wait_procs(children, timeout=10)
    assert alive == []


def test_adaptive_batches_cover_every_item_once_and_follow_the_cost():
    from planetary_twin.studies.dask_map import TARGET_TASK_S, _BatchSizer

    n, workers, cost = 10_000, 2, 1e-3  # 1 ms per item
    sizer = _BatchSizer(n, workers, None)
    spans = [sizer.next() for _ in range(sizer.in_flight)]  # the probes
    assert all(b - a == sizer.probe for a, b in spans)
    while sizer.left:
        a, b = spans[len(spans) - sizer.in_flight]  # the oldest batch in flight completes
        sizer.done(b - a, (b - a) * cost)
        spans.append(sizer.next())
    starts = [a for a, _ in spans]
    assert starts == sorted(starts) and spans[0][0] == 0 and spans[-1][1] == n
    assert all(b0 == a1 for (_, b0), (a1, _) in zip(spans, spans[1:]))  # contiguous
    sizes = [b - a for a, b in spans]
    # in the bulk ~0.5 s of work per task; at the end at most half a worker's share left
    assert max(sizes) == round(TARGET_TASK_S / cost)
    assert sizes[-1] <= 2 and sizes[-3] <= sizes[len(sizes) // 2]
    fixed = _BatchSizer(10, 3, 4)
    assert [fixed.next() for _ in range(3)] == [(0, 4), (4, 8), (8, 10)]
