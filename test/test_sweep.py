"""Campaigns: the campaign file, tiny real campaigns on the local pool and on a local Ray instance, resume after a
kill, a failing case recorded. Each case is a real headless run of 2 s of sim (a few seconds of wall time)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from centauro_payload_walk.cli.payload_walk import main as payload_walk
from centauro_payload_walk.sweep.backends import RAY_LOOPBACK_ENV, RAY_LOOPBACK_INIT, LocalPool, RayCluster
from centauro_payload_walk.sweep.campaign import CampaignError, Case, load_campaign, parse_campaign
from centauro_payload_walk.sweep.case_runner import run_case
from centauro_payload_walk.sweep.engine import results_columns, run_campaign
from centauro_payload_walk.sweep.results import ResultsFile

TINY = {"name": "tiny", "scenario": "test-1", "duration_s": 2.0,
        "parameters": {"payload_per_hand_kg": [0.0, 10.0], "gamma": [1.0], "mode": ["reactive", "nominal"]}}


def write(path: Path, document: dict) -> Path:
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    return path


@pytest.mark.parametrize(("change", "field"), [
    ({"parameters": {"gamma": [1.0, -1.0]}}, "parameters.gamma[1]"),
    ({"parameters": {"gamm": [1.0]}}, "parameters.gamm"),
    ({"parameters": {"mode": ["reactive", "fast"]}}, "parameters.mode[1]"),
    ({"parameters": {"w_min": [0.5], "w_max": [0.8]}}, "parameters"),  # 4 w_min > 1: the planner refuses the case
    ({"parameters": {"gamma": {"min": 0.0, "max": 1.0}}}, "parameters.gamma"),  # a range needs random sampling
    ({"sample": "random", "samples": 0}, "samples"),
    ({"scenario": "no-such-scenario"}, "scenario"),
    ({"duration_s": -3}, "duration_s"),
    ({"speed": 1}, "speed"),
])
def test_a_bad_campaign_file_gives_one_error_naming_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                               change: dict, field: str) -> None:
    path = write(tmp_path / "bad.yaml", {**TINY, **change})
    with pytest.raises(CampaignError) as error:
        load_campaign(path)
    assert error.value.field == field
    assert payload_walk(["sweep", str(path), "--results", str(tmp_path / "r.csv")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and lines[0].startswith("payload_walk sweep: error:"), lines
    assert not (tmp_path / "r.csv").exists()  # nothing ran


def test_grid_and_seeded_random_expansion_with_stable_case_ids() -> None:
    grid = parse_campaign({**TINY})
    cases = grid.cases
    assert len(cases) == 4 and len({c.case_id for c in cases}) == 4
    assert [c.case_id for c in parse_campaign({**TINY, "name": "other"}).cases] == [c.case_id for c in cases]
    random = {**TINY, "sample": "random", "samples": 5, "sample_seed": 7,
              "parameters": {"gamma": {"min": 0.0, "max": 2.0}, "seed": {"min": 0, "max": 100}, "mode": ["nominal"]}}
    first, again = parse_campaign(random).cases, parse_campaign(random).cases
    assert [c.inputs for c in first] == [c.inputs for c in again]
    other = parse_campaign({**random, "sample_seed": 8}).cases
    assert [c.inputs for c in first] != [c.inputs for c in other]
    assert all(0.0 <= c.values["gamma"] <= 2.0 and isinstance(c.values["seed"], int) for c in first)
    case = Case("test-3", 5.0, (("payload_left_kg", 12.0), ("step_height_m", 0.0), ("vx_mps", 0.03),
                                ("arm_pose", "pose-2"), ("w_max", 0.7), ("preset", "param-2")))
    scenario = case.build_scenario(grid.base_scenario)
    assert scenario.initial_payload_kg == (12.0, 10.0) and not scenario.terrain.step_enabled
    assert {s.vx_mps for s in scenario.velocity_profile} == {0.0, 0.03}
    assert scenario.arm_poses[0].pose == "pose-2"
    assert case.overrides() == {"com_planner": {"w_max": 0.7}, "com_estimator": {"preset": "param-2"}}


def test_a_failing_case_is_a_row_with_its_error() -> None:
    row = run_case(Case("no-such-scenario", 2.0, ()))
    assert row["status"] == "error" and "no-such-scenario" in row["error"] and row["host"]


def test_tiny_campaign_on_the_local_pool_then_its_report(tmp_path: Path) -> None:
    campaign = parse_campaign(TINY)
    results = tmp_path / "tiny.csv"
    progress = run_campaign(campaign, results, LocalPool(workers=2))
    assert (progress.total, progress.ran, progress.failed) == (4, 4, 0)
    rows = ResultsFile(results, results_columns(campaign)).rows()
    assert sorted(r["case_id"] for r in rows) == sorted(c.case_id for c in campaign.cases)
    for row in rows:
        assert row["status"] == "ok" and row["fell"] == "False" and float(row["sim_time_s"]) == pytest.approx(2.0)
        assert float(row["wall_time_s"]) > 0.0 and row["host"] and int(row["pid"]) != os.getpid()
        assert 0.0 <= float(row["zmp_violation_share"]) <= 1.0
        assert float(row["com_offset_error_mean_m"]) < 0.1
    unloaded = [r for r in rows if r["payload_per_hand_kg"] == "0.0"]
    assert all(float(r["payload_mass_error_after_settling_max_kg"]) < 2.0 for r in unloaded)  # judged per row
    again = run_campaign(campaign, results, LocalPool(workers=2))
    assert (again.skipped, again.ran) == (4, 0)  # everything done: nothing runs
    assert payload_walk(["sweep", str(write(tmp_path / "tiny.yaml", TINY)), "--results", str(results),
                         "--report", "--out", str(tmp_path / "report")]) == 0
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| gamma |" in report and "reactive" in report and "nominal" in report
    assert (tmp_path / "report" / "capacity_map.png").stat().st_size > 10_000


def test_a_campaign_whose_scenario_breaks_records_every_case_and_retries_them(tmp_path: Path) -> None:
    scenario = tmp_path / "walk.yaml"
    good = yaml.safe_load((Path(__file__).parents[1] / "scenarios" / "test-1.yaml").read_text())
    write(scenario, good)
    campaign = parse_campaign({**TINY, "scenario": str(scenario), "parameters": {"payload_per_hand_kg": [0, 5]}})
    write(scenario, {**good, "duration_s": -1})  # broken after validation: every worker fails to load it
    results = tmp_path / "r.csv"
    progress = run_campaign(campaign, results, LocalPool(workers=2))
    assert (progress.ran, progress.failed) == (2, 2)
    rows = ResultsFile(results, results_columns(campaign)).rows()
    assert all(r["status"] == "error" and "duration_s" in r["error"] for r in rows)
    write(scenario, good)
    assert run_campaign(campaign, results, LocalPool(workers=2)).ran == 0  # recorded errors count as done
    retried = run_campaign(campaign, results, LocalPool(workers=2), retry_failed=True)
    assert (retried.ran, retried.failed) == (2, 0)


def test_an_interrupted_campaign_resumes_after_the_sweep_process_is_killed(tmp_path: Path) -> None:
    document = {**TINY, "parameters": {"payload_per_hand_kg": [0.0, 2.0, 4.0, 6.0, 8.0]}}
    path = write(tmp_path / "kill.yaml", document)
    results = tmp_path / "kill.csv"
    sweep = subprocess.Popen([sys.executable, "-m", "centauro_payload_walk.cli.payload_walk", "sweep", str(path),
                              "--results", str(results), "--workers", "1"],
                             start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    campaign = load_campaign(path)
    file = ResultsFile(results, results_columns(campaign))
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not file.rows() and sweep.poll() is None:
            time.sleep(0.05)
        os.killpg(sweep.pid, signal.SIGKILL)  # the sweep and its pool worker, mid-campaign
    finally:
        sweep.wait(timeout=30)
    done_before = {r["case_id"] for r in file.rows()}
    assert 1 <= len(done_before) < 5, "the kill came before the first or after the last case"
    progress = run_campaign(campaign, results, LocalPool(workers=2))
    assert (progress.skipped, progress.ran) == (len(done_before), 5 - len(done_before))
    ids = [r["case_id"] for r in file.rows()]
    assert sorted(ids) == sorted(c.case_id for c in campaign.cases)  # each case exactly once


def _listening_sockets() -> list[tuple[str, int]]:
    """(local address, pid) of every listening TCP socket, from `ss -ltnpH`."""
    output = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
    found = []
    for line in output.splitlines():
        fields = line.split()
        for pid in re.findall(r"pid=(\d+)", line):
            found.append((fields[3], int(pid)))
    return found


def _descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    found, stack = {root}, [root]
    while stack:
        for child in children.get(stack.pop(), []):
            found.add(child)
            stack.append(child)
    return found


def test_tiny_campaign_on_a_local_ray_instance_listening_on_loopback_only(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in RAY_LOOPBACK_ENV.items():  # before ray is imported: it reads them then
        monkeypatch.setenv(name, value)
    assert "ray" not in sys.modules
    import ray  # installed by ./scripts/run_tests.sh (requirements-ray.txt)

    ray.init(num_cpus=2, log_to_driver=False, configure_logging=False, **RAY_LOOPBACK_INIT)
    try:
        campaign = parse_campaign({**TINY, "parameters": {"payload_per_hand_kg": [0.0, 10.0], "seed": [1]}})
        progress = run_campaign(campaign, tmp_path / "ray.csv", RayCluster("auto"))
        assert (progress.ran, progress.failed) == (2, 0)
        rows = ResultsFile(tmp_path / "ray.csv", results_columns(campaign)).rows()
        assert all(r["status"] == "ok" and int(r["pid"]) != os.getpid() for r in rows)
        ours = _descendants(os.getpid())
        sockets = [(address, pid) for address, pid in _listening_sockets() if pid in ours]
        assert len(sockets) >= 3, sockets  # GCS, raylet, workers: Ray really listens
        loopback = ("127.0.0.1:", "[::ffff:127.0.0.1]:", "[::1]:", "localhost:")
        assert all(address.startswith(loopback) for address, _ in sockets), sockets
    finally:
        ray.shutdown()
