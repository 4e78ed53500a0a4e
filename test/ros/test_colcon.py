"""colcon build of the package in a temporary workspace, then the node found and started
the way ``ros2 run planetary_twin node`` finds it, fed over DDS and stopped with SIGINT.

Needs colcon (colcon-core, colcon-ros, colcon-python-setup-py, colcon-bash) in the
interpreter's environment; skipped otherwise. Takes ~7 s (build ~2 s), so it is not
marked slow.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from node_harness import (
    DOMAIN_ID,
    Driver,
    make_context,
    make_executor,
    own_domain,
    remove_new_shm,
    shm_segments,
    spin_until,
)

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
COLCON = shutil.which("colcon", path=str(BIN)) or shutil.which("colcon")
IGNORE = shutil.ignore_patterns(
    ".git", ".venv", "build", "install", "log", "__pycache__", "*.egg-info", ".pytest_cache", "out"
)
MS = 1_000_000

pytestmark = pytest.mark.skipif(COLCON is None, reason="colcon is not installed")


def _clean_env(tmp: Path) -> dict:
    """An environment without this checkout on any path: only the venv's tools."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "COLCON")
    }
    env["PATH"] = os.pathsep.join([str(BIN), "/usr/bin", "/bin"])
    env["HOME"] = str(tmp)
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp("ws")
    shutil.copytree(REPO, ws / "src" / "planetary_twin", ignore=IGNORE)
    env = _clean_env(ws)
    res = subprocess.run(
        [COLCON, "build", "--symlink-install", "--base-paths", "src"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return ws, env


def _in_workspace(ws: Path, env: dict, command: str, **kwargs):
    """Run ``command`` in bash with install/setup.bash sourced (as a ROS user would)."""
    script = (
        f"source {ws}/install/setup.bash && "
        f'export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:{sys.prefix}" && {command}'
    )
    return subprocess.Popen(["bash", "-c", script], cwd=ws, env=env, **kwargs)


def test_build_installs_the_ros2_run_layout(workspace):
    ws, _ = workspace
    prefix = ws / "install" / "planetary_twin"
    assert (prefix / "lib" / "planetary_twin" / "node").exists()
    assert (prefix / "share" / "planetary_twin" / "package.xml").exists()
    assert (prefix / "share" / "planetary_twin" / "launch" / "twin.launch.py").exists()
    assert (prefix / "share" / "planetary_twin" / "config" / "node_params.yaml").exists()
    assert (
        prefix / "share" / "ament_index" / "resource_index" / "packages" / "planetary_twin"
    ).exists()


def test_ros2_run_node_starts_publishes_and_stops_on_sigint(workspace):
    ws, env = workspace
    find = (
        'python -c "import os; from ament_index_python.packages import '
        "get_package_prefix as g; print(os.path.join(g('planetary_twin'), 'lib', "
        "'planetary_twin', 'node'))\""
    )
    proc = _in_workspace(ws, env, find, stdout=subprocess.PIPE, text=True)
    exe = proc.communicate(timeout=60)[0].strip()
    assert proc.returncode == 0 and Path(exe).is_file() and os.access(exe, os.X_OK)
    assert Path(exe).resolve().is_relative_to(ws.resolve())

    before = shm_segments()
    # a ROS domain of its own (once the node matched here and received nothing)
    domain = own_domain(60)
    env = dict(env, ROS_DOMAIN_ID=str(domain))
    node = _in_workspace(
        ws,
        env,
        f"exec {exe} --ros-args -p use_sim_time:=true -p statistics_window_s:=0.1",
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    context = make_context(domain)
    windows, first_mesh = 0, None
    try:
        driver = Driver(context)
        ex = make_executor(context, driver.node)
        assert spin_until(
            ex,
            lambda: (
                driver.node.count_subscribers("input_speed") > 0
                and driver.node.count_publishers("load_sharing") > 0
            ),
            60.0,
        )
        t = 100 * 1_000_000_000
        deadline = time.monotonic() + 120.0  # wall clock: a loaded machine is slow, not wrong
        while time.monotonic() < deadline:
            if len(driver.received["load_sharing"]) >= 2:
                break
            driver.publish_clock(t)
            driver.publish_inputs(60.0, 400.0)
            ex.spin_once(timeout_sec=0.005)
            t += 10 * MS
        windows = len(driver.received["load_sharing"])
        first_mesh = driver.received["mesh_forces"][-1].name[0] if windows else None
        ex.shutdown()
        driver.destroy()
    finally:
        rclpy.try_shutdown(context=context)
        node.send_signal(signal.SIGINT)
        try:
            out = node.communicate(timeout=30)[0]
        except subprocess.TimeoutExpired:
            node.kill()
            out = node.communicate()[0]
            remove_new_shm(before)
    assert windows >= 2, f"{windows} load_sharing windows from the node; its output:\n{out}"
    assert first_mesh == "sun_planet_1"
    assert node.returncode == 0, out
    assert "twin of" in out
