"""Both installs work: colcon (ament_python, for `ros2 run`) and pip (console scripts of the same names)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXECUTABLES = ("sim_bridge", "stand_commander", "com_estimator", "com_planner", "whole_body_controller",
               "scenario_driver", "bag_recorder", "node_group", "sim_bridge_with_controller", "payload_walk")
SKIP = shutil.ignore_patterns(".git", ".venv", "build", "install", "log", "bags", "__pycache__", "*.egg-info", "out")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    workspace = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(ROOT, workspace / "src" / "centauro_payload_walk", ignore=SKIP)
    colcon = Path(sys.executable).parent / "colcon"
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    result = subprocess.run([str(colcon), "build", "--base-paths", "src"], cwd=workspace, env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return workspace / "install" / "centauro_payload_walk"


def test_colcon_installs_executables_where_ros2_run_looks(colcon_install: Path) -> None:
    lib = colcon_install / "lib" / "centauro_payload_walk"
    for name in EXECUTABLES:
        assert (lib / name).is_file(), f"{name} not in {lib}"
        assert os.access(lib / name, os.X_OK)
    marker = colcon_install / "share" / "ament_index" / "resource_index" / "packages" / "centauro_payload_walk"
    assert marker.is_file()
    share = colcon_install / "share" / "centauro_payload_walk"
    for data in ("package.xml", "config/sim_bridge.yaml", "config/shared.yaml", "msg_defs/topics.yaml",
                 "dds/udp_loopback.xml"):
        assert (share / data).is_file(), data
    assert list((share / "launch").glob("*.launch.py")), "launch file not installed"


def test_colcon_install_finds_its_data_through_the_ament_index(colcon_install: Path, tmp_path: Path) -> None:
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_install), PYTHONPATH=str(site))
    code = "from centauro_payload_walk.resources import share_dir; print(share_dir())"
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()) == colcon_install / "share" / "centauro_payload_walk"


def test_pip_console_scripts_exist_with_the_same_names() -> None:
    bin_dir = Path(sys.executable).parent
    for name in EXECUTABLES:
        assert (bin_dir / name).is_file(), f"console script {name} missing from {bin_dir}"
    result = subprocess.run([str(bin_dir / "payload_walk"), "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "demo" in result.stdout
