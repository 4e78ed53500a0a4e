"""`planetary-twin replay` as a CI check: expectations, JUnit, golden files, safe outputs.

Bags of 0.3-0.6 s at 100 Hz keep each replay well under a second.
"""

import json
import os
import re
import xml.etree.ElementTree as ET

import pytest
from bag_factory import write_bag

from planetary_twin.cli.replay import main_single
from planetary_twin.model.config import default_config_path
from planetary_twin.replay.bag_replay import replay_bag
from planetary_twin.replay.expectations import ExpectationError, parse_expectation
from planetary_twin.twin.pipeline import PipelineSettings

MS = 1_000_000
CASE2 = default_config_path().parent / "case2.yaml"  # the default without planet 1's error


def _samples(n, speed=60.0, torque=500.0, start_ns=1_000_000_000):
    return [(start_ns + k * 10 * MS, speed, torque) for k in range(n)]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """0.6 s rosbag2 MCAP directory (61 samples per input)."""
    return write_bag(tmp_path_factory.mktemp("bag") / "run", "rosbag2-mcap", _samples(61))


def _run(capsys, *argv):
    rc = main_single([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _strict(text):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_expectations_exit_status_table_and_junit(bag, tmp_path, capsys):
    """Kγ = N max(share) >= 1 and DLR > 0 always hold; Kγ < 1 never does."""
    junit = tmp_path / "report.xml"
    argv = [bag, "--window", "0.2", "--expect", "kgamma>=1.0", "--expect", "max_dlr>0"]
    rc, out, err = _run(capsys, *argv, "--expect", "kgamma_max < 1", "--junit", junit)
    summary = _strict(out)
    assert rc == 1
    lines = err.strip().splitlines()
    assert lines[0] == "1 of 3 expectations failed:"
    row = lines[2].split()
    assert row[:4] == ["kgamma_max", "<", "1", f"{summary['kgamma_max']:.6g}"]
    worst = max(range(3), key=lambda i: summary_windows(bag, i))
    assert f"{0.2 * worst + 1.0:.3f}-{0.2 * worst + 1.2:.3f} s" in lines[2]
    suite = ET.parse(junit).getroot().find("testsuite")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == ["kgamma>=1.0", "max_dlr>0", "kgamma_max < 1"]
    assert [c.find("failure") is not None for c in cases] == [False, False, True]
    assert suite.get("tests") == "3" and suite.get("failures") == "1"
    rc, out, err = _run(capsys, *argv, "--expect", "share.planet_1>0", "--expect", "failures==0")
    assert rc == 0 and err == ""


def test_life_expectations(tmp_path, capsys):
    """Life names: per gear and mode, and the worst over them; no damage = infinite life."""
    quiet = write_bag(tmp_path / "q", "rosbag2-mcap", _samples(21, torque=200.0))
    rc, out, err = _run(
        capsys,
        quiet,
        "--window",
        "0.1",
        "--expect",
        "life.damage_max<=0",
        "--expect",
        "life.remaining_life_h_min>=1e9",
    )
    assert rc == 0, err
    hot = write_bag(tmp_path / "h", "rosbag2-mcap", _samples(21, torque=4000.0))
    rc, out, err = _run(
        capsys,
        hot,
        "--window",
        "0.1",
        "--expect",
        "life.damage_max>0",
        "--expect",
        "life.remaining_life_h_min>=1e9",
        "--expect",
        "life.planet_1.bending.damage>life.planet_2.bending.damage",
    )
    assert rc == 2 and "is not a number" in err  # a limit is a number, not a name
    rc, out, err = _run(
        capsys,
        hot,
        "--window",
        "0.1",
        "--expect",
        "life.damage_max>0",
        "--expect",
        "life.remaining_life_h_min>=1e9",
    )
    rows = {(r["gear"], r["mode"]): r for r in _strict(out)["life"]["gears"]}
    worst = min(
        (r for r in rows.values() if r["remaining_life_h"] is not None),
        key=lambda r: r["remaining_life_h"],
    )
    assert worst["remaining_life_h"] == pytest.approx(
        (1 - worst["damage"]) / worst["damage_per_hour"], rel=1e-9
    )
    assert rc == 1 and err.splitlines()[0] == "1 of 2 expectations failed:"
    assert f"{worst['remaining_life_h']:.6g}" in err.splitlines()[2]


_WINDOWS = {}


def summary_windows(bag, i):
    """Kγ of window i of the 0.2 s-window replay (computed once)."""
    if bag not in _WINDOWS:
        summary = replay_bag(bag, settings=PipelineSettings(statistics_window_s=0.2))
        _WINDOWS[bag] = summary["windows"]
    return _WINDOWS[bag][i]["kgamma"]


@pytest.mark.parametrize(
    "text",
    ["kgamma<=", "kgamma=1.3", "<=1.3", "kgamma<=abc", "kgamma<=inf", "kgamma<=nan", "", "k g<1"],
)
def test_malformed_expressions_are_one_line_exit_2(text, bag, capsys):
    with pytest.raises(ExpectationError):
        parse_expectation(text)
    rc, out, err = _run(capsys, bag, "--expect", text)
    assert rc == 2 and out == ""  # refused before anything is replayed
    assert err.startswith("error: --expect: ") and err.count("\n") == 1


def test_unknown_names_and_topics_are_one_line_exit_2(bag, capsys):
    rc, _, err = _run(capsys, bag, "--window", "0.2", "--expect", "kgama<=1.3")
    assert rc == 2 and err.count("\n") == 1
    assert "no 'kgama' in the summary" in err and "share.planet_4" in err
    rc, out, err = _run(capsys, bag, "--speed-topic", "/gearbox/rotor_speed")
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "--speed-topic: '/gearbox/rotor_speed' is not in" in err
    assert "/input_speed (std_msgs/msg/Float64)" in err


def test_vibration_options_are_checked_before_the_replay(bag, capsys):
    for argv, text in (
        (["--vibration-revolutions", "4"], "error: --vibration-revolutions: needs --vibration"),
        (
            ["--vibration", "--vibration-sideband-warn-db", "20"],
            "error: --vibration-sideband-warn-db: 20 dB must not exceed",
        ),
        (  # the bag has no accelerometer: named with the option, the bag's topics listed
            ["--vibration", "--vibration-measured-type", "imu"],
            "error: --vibration-measured-topic: 'accelerometer' is not in",
        ),
    ):
        rc, out, err = _run(capsys, bag, *argv)
        assert rc == 2 and out == "" and err.count("\n") == 1 and err.startswith(text), err


def test_golden_comparison_with_itself_passes_and_with_another_config_fails(bag, tmp_path, capsys):
    golden = tmp_path / "golden.mcap"
    assert _run(capsys, bag, "-o", golden, "--window", "0.2")[0] == 0
    rc, out, err = _run(capsys, bag, "--window", "0.2", "--compare", golden)
    assert rc == 0 and "passed" in err and _strict(out)["output"] is None
    assert "/mesh_forces 60" in err and "/load_sharing 3" in err
    junit = tmp_path / "golden.xml"
    rc, _, err = _run(
        capsys, bag, "--window", "0.2", "--config", CASE2, "--compare", golden, "--junit", junit
    )
    assert rc == 1
    head, *diffs = err.strip().splitlines()
    assert (
        "values differ, in messages /load_sharing 3, /mesh_forces/max 3, /mesh_forces 60" in head
    )
    lines = [
        re.match(r"^(\S+) (\w+)\[(\w+)\].* at (\S+) s: (\S+) vs golden (\S+)$", d.strip())
        for d in diffs[:-1]
    ]
    assert all(lines), diffs
    assert [m[1] for m in lines] == ["/load_sharing"] * 3 + ["/mesh_forces/max"] * 3 + [
        "/mesh_forces"
    ] * 5
    assert diffs[-1].strip() == "... and 55 more messages"
    share = lines[0]  # the first window: planets 2 and 4 carry ~nothing with the error
    assert share[2] == "effort" and share[3] in ("planet_2", "planet_4")
    assert float(share[4]) == pytest.approx(1.2)  # end of the first 0.2 s window
    assert float(share[5]) == pytest.approx(0.25, abs=0.02) and abs(float(share[6])) < 0.01
    (case,) = ET.parse(junit).getroot().iter("testcase")
    assert case.get("name") == "golden golden.mcap" and case.find("failure") is not None
    # a loose enough tolerance accepts the other config's outputs
    rc, _, err = _run(
        capsys,
        bag,
        "--window",
        "0.2",
        "--config",
        CASE2,
        "--compare",
        golden,
        "--rtol",
        "10",
        "--atol",
        "1e9",
    )
    assert rc == 0, err


def test_output_never_destroys_the_input_or_an_existing_file(bag, tmp_path, capsys):
    """Issue 8: `replay IN -o IN` used to overwrite its input (exit 0)."""
    mcap = write_bag(tmp_path / "single", "rosbag2-mcap", _samples(31)) / "single.mcap"
    before = mcap.read_bytes()
    (tmp_path / "link.mcap").symlink_to(mcap)
    os.link(mcap, tmp_path / "hard.mcap")
    for out in (mcap, tmp_path / "link.mcap", tmp_path / "hard.mcap"):
        rc, stdout, err = _run(capsys, mcap, "-o", out)
        assert rc == 2 and stdout == "" and err.count("\n") == 1
        assert "is the input" in err and err.startswith("error: --output: ")
    rc, _, err = _run(capsys, mcap.parent, "-o", mcap.parent / "new.mcap")
    assert rc == 2 and "inside the input bag" in err
    assert mcap.read_bytes() == before
    existing = tmp_path / "existing.mcap"
    existing.write_bytes(b"keep me")
    rc, _, err = _run(capsys, mcap, "-o", existing)
    assert rc == 2 and "exists; pass --force" in err and existing.read_bytes() == b"keep me"
    assert _run(capsys, mcap, "-o", existing, "--force")[0] == 0
    assert existing.stat().st_size > 1000
    with pytest.raises(ValueError, match="is the input"):
        replay_bag(mcap, mcap)


def test_a_bag_shorter_than_a_window_gives_strict_json(tmp_path, capsys):
    """Issue 8: printed NaN and Infinity; now a partial window, or null plus a reason."""
    short = write_bag(tmp_path / "short", "ros1", _samples(31))  # 0.3 s
    rc, out, _ = _run(capsys, short, "--window", "1")
    summary = _strict(out)
    assert rc == 0 and summary["partial"] is True
    assert summary["kgamma"] >= 1.0 and sum(summary["planet_share"]) == pytest.approx(1.0)
    assert "partial window" in summary["reasons"]["kgamma"]
    one = write_bag(tmp_path / "one", "ros1", _samples(1))
    rc, out, _ = _run(capsys, one, "--expect", "kgamma<=1.3")
    summary = _strict(out)
    assert rc == 1 and summary["kgamma"] is None and summary["rtf"] is None
    assert summary["reasons"]["kgamma"].startswith("no statistics window")
    assert summary["reasons"]["rtf"]
    assert summary["kgamma_reason"] == summary["reasons"]["kgamma"]  # the --json convention


@pytest.mark.parametrize(
    "option, value",
    [
        ("--output-rate", "inf"),
        ("--output-rate", "1e10"),
        ("--output-rate", "0"),
        ("--output-rate", "nan"),
        ("--window", "inf"),
        ("--window", "0"),
        ("--window", "1e9"),
        ("--rtol", "-1"),
        ("--speed-unit", "rps"),
        ("--vibration-revolutions", "0"),
        ("--vibration-block", "inf"),
        ("--vibration-measured-type", "wav"),
        ("--vibration-noise-floor", "nan"),
        ("--excited-steps-per-mesh-period", "8"),
        ("--fox-goodwin-steps-per-mode-period", "3"),
        ("--low-speed-steps-per-mesh-period", "2"),
    ],
)
def test_bad_ranges_are_one_line_naming_the_option(option, value, bag, capsys):
    """Issue 8: --output-rate inf/1e10 raised ZeroDivisionError, --window inf OverflowError."""
    with pytest.raises(SystemExit) as exc:
        main_single([str(bag), option, value])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and err.startswith(f"error: {option}")
    with pytest.raises(ValueError, match="outside"):
        replay_bag(bag, settings=PipelineSettings(output_rate_hz=2000.0))


def test_the_step_options_reach_the_twin_as_the_node_parameters_do(tmp_path, capsys):
    """--low-speed-steps-per-mesh-period 0 replays with 24 steps per mesh period where the
    twin takes 16 (a node run with low_speed_steps_per_mesh_period:=0): the summary is
    the settings' own, and the two step sizes agree within the documented 0.45 %."""
    slow = write_bag(tmp_path / "slow", "rosbag2-mcap", _samples(61, speed=20.0))  # 191 rpm
    rc, out, _ = _run(capsys, slow, "--low-speed-steps-per-mesh-period", "0")
    assert rc == 0
    cli = json.loads(out)
    off = replay_bag(slow, settings=PipelineSettings(low_speed_steps_per_mesh_period=0.0))
    on = replay_bag(slow)  # the twin's 16
    assert cli["max_dlr"] == off["max_dlr"] and cli["kgamma"] == off["kgamma"]
    assert on["max_dlr"] != off["max_dlr"]  # other steps
    assert on["max_dlr"] == pytest.approx(off["max_dlr"], rel=4.5e-3)


def test_input_errors_exit_2(bag, tmp_path, capsys):
    """docs/cli.md: 2 for usage and input errors (replay exited 1)."""
    for argv, text in (
        (["--compare", tmp_path / "no.mcap"], "error: --compare: "),
        (["--junit", tmp_path / "no" / "r.xml"], "error: --junit: the folder of"),
    ):
        rc, out, err = _run(capsys, bag, *argv)
        assert rc == 2 and out == "" and err.startswith(text) and err.count("\n") == 1
    rc, _, err = _run(capsys, tmp_path / "missing.mcap")
    assert rc == 2 and "no such file" in err and err.count("\n") == 1
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag")
    rc, _, err = _run(capsys, junk)
    assert rc == 2 and err.startswith("error: replay: cannot read") and err.count("\n") == 1
