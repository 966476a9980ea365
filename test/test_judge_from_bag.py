"""The scenario driver judging a recorded run from the recorder's bag (`judge_bag_path`), over real DDS, beside a
driver judging the same run live."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import yaml
from rclpy.parameter import Parameter

from centauro_payload_walk.contract import topic_name

SHORT = {"description": "standing, 1.5 s", "duration_s": 1.5, "payload_kg": {"left": 0.0, "right": 0.0},
         "arm_poses": [{"t": 0.0, "pose": "pose-1"}], "cmd_vel": [{"t": 0.0, "vx": 0.0}]}


def _metrics(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads((path / "metrics.json").read_text())  # type: ignore[no-any-return]
    except (OSError, ValueError):  # not yet, or half written
        return None


def test_the_driver_judges_the_recorded_samples_from_the_bag(spinner: Any, tmp_path: Path) -> None:
    from centauro_payload_walk.ros.recorder_node import BagRecorder
    from centauro_payload_walk.ros.scenario_driver_node import ScenarioDriver
    from sim_bridge.bridge_node import SimBridgeNode

    scenario = tmp_path / "standing.yaml"
    scenario.write_text(yaml.safe_dump(SHORT))
    bag = tmp_path / "bag"
    # never flushed on its own before the end: what the bag driver judges is on disk through /bag_recorder/flush
    spinner.add(BagRecorder(parameter_overrides=[Parameter("bag_path", value=str(bag)),
                                                 Parameter("use_sim_time", value=True),
                                                 Parameter("flush_period_s", value=3600.0)]))
    drivers = {}
    for name, judge_bag in (("scenario_driver", str(bag)), ("live_judge", "")):
        drivers[name] = spinner.add(ScenarioDriver(node_name=name, parameter_overrides=[
            Parameter("scenario", value=str(scenario)), Parameter("mode", value="nominal"),
            Parameter("results_dir", value=str(tmp_path / name)), Parameter("exit_when_done", value=False),
            Parameter("judge_bag_path", value=judge_bag)]))
    # last: the judges' readers are up before the first tick (the simulator steps on the wall clock from its start)
    spinner.add(SimBridgeNode(parameter_overrides=[Parameter("lockstep", value=False)]))
    spinner.wait_for(lambda: all(_metrics(tmp_path / name) for name in drivers), 120.0, "both drivers' metrics.json")
    from_bag, live = (_metrics(tmp_path / name) for name in drivers)
    assert from_bag is not None and live is not None

    # the bag driver has no reader of a judged topic (one delivery per message, to the recorder) but the payload's
    graph = drivers["live_judge"]
    readers = {key: {i.node_name for i in graph.get_subscriptions_info_by_topic(topic_name(key))}
               for key in ("gt_zmp", "est_com_offset", "gt_support_polygon", "gt_payload_mass")}
    assert readers["gt_zmp"] == readers["gt_support_polygon"] == {"bag_recorder", "live_judge"}, readers
    assert readers["gt_payload_mass"] == {"bag_recorder", "live_judge", "scenario_driver"}, readers

    assert from_bag["warnings"] == [], from_bag["warnings"]  # the bag reached the end: no "judged from the bag: ..."
    zmp, live_zmp = from_bag["zmp_violation"], live["zmp_violation"]
    assert zmp["available"] and zmp["samples"] >= 0.9 * SHORT["duration_s"] * 200  # every tick's, until the end
    # both keep what arrived before the end by a sim clock of their own, the recorder's and the live judge's, which
    # lag apart under load (7 samples, 35 ms, in a loaded CI on 2026-12-18): within 0.1 s of sim
    assert abs(zmp["samples"] - live_zmp["samples"]) <= 20 and zmp["share"] == live_zmp["share"] == 0.0
    assert from_bag["falls"]["fell"] is False and from_bag["falls"]["available"]
    assert abs(from_bag["duration_s"] - live["duration_s"]) <= 0.01 and from_bag["duration_s"] >= 1.45
    loop_nodes = set(from_bag["loop_times"]["nodes"])
    assert {"/sim_bridge", "/bag_recorder"} <= loop_nodes, loop_nodes  # /diagnostics, from the bag too


def test_without_a_recorder_the_driver_judges_what_the_bag_has_and_says_so(spinner: Any, tmp_path: Path,
                                                                           monkeypatch: Any) -> None:
    """No recorder answers /bag_recorder/flush and the bag never appears: after BAG_WAIT_S the driver still ends its
    run, with nothing judged and the reason among the metrics' warnings (and logged as an error)."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from centauro_payload_walk.ros import scenario_driver_node
    from centauro_payload_walk.ros.scenario_driver_node import ScenarioDriver

    monkeypatch.setattr(scenario_driver_node, "BAG_WAIT_S", 1.0)
    scenario = tmp_path / "standing.yaml"
    scenario.write_text(yaml.safe_dump({**SHORT, "duration_s": 0.2}))
    driver = spinner.add(ScenarioDriver(parameter_overrides=[
        Parameter("scenario", value=str(scenario)), Parameter("mode", value="nominal"),
        Parameter("results_dir", value=str(tmp_path / "judged")), Parameter("exit_when_done", value=False),
        Parameter("judge_bag_path", value=str(tmp_path / "no-bag"))]))
    clock = spinner.add(Node("test_clock")).create_publisher(Clock, topic_name("clock"), 10)
    spinner.wait_for(lambda: clock.get_subscription_count() > 0, 10.0, "the driver's /clock reader")
    tick = Clock()
    for k in range(60):  # 0.3 s of sim time, past the scenario's end
        tick.clock.nanosec = 5_000_000 * k
        clock.publish(tick)
    spinner.wait_for(lambda: _metrics(tmp_path / "judged") is not None, 30.0, "metrics.json")
    metrics = _metrics(tmp_path / "judged")
    assert metrics is not None and driver.done
    assert any(w.startswith("judged from the bag: ") and "no-bag" in w and "does not exist" in w
               for w in metrics["warnings"]), metrics["warnings"]
    assert metrics["zmp_violation"]["available"] is False


def test_a_bag_diagnostics_message_the_deserialiser_cannot_read_is_counted_and_dropped() -> None:
    from centauro_payload_walk.ros.judged_samples import JudgedSamples
    from centauro_payload_walk.ros.scenario_driver_node import ScenarioDriver

    judged = JudgedSamples()
    ScenarioDriver._add_diagnostics(judged, 1.0, b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a status count of 2^31 - 1
    assert judged.malformed == 1


def test_judged_from_a_bag_samples_are_cut_at_the_end_by_their_stamps_not_by_when_the_recorder_took_them() -> None:
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message

    from centauro_payload_walk.ros.judged_samples import JudgedSamples

    judged = JudgedSamples(until_s=1.5)
    for stamp_s in (1.0, 1.49, 1.5, 2.0):  # a lagging recorder took all of them at 3 s
        sample = PointStamped()
        sample.header.stamp.sec, sample.header.stamp.nanosec = int(stamp_s), round((stamp_s % 1.0) * 1e9)
        judged.add("gt_zmp", 3.0, serialize_message(sample))
    run = judged.flush().run_data("cut")
    assert run.series["gt_zmp"].stamp_s.tolist() == pytest.approx([1.0, 1.49])
    assert judged.first_stamp_s == {"gt_zmp": pytest.approx(1.0)}  # what the driver's late-start warning reads


RECORDER_DELAY_S = 8.0  # [s, wall clock] past the other nodes' start-up (3-8 s at load ~10 on 2 cores)


@pytest.mark.scenario
@pytest.mark.parametrize("start_waits", [True, False])
def test_a_recorder_up_late_still_has_the_run_from_its_first_step_in_lockstep(tmp_path: Path,
                                                                              start_waits: bool) -> None:
    """The lockstep graph with its bag judged (`payload_walk up --record PATH`), the recorder started 8 s after the
    other nodes: the simulator's first step waits for it (sim_bridge startup_readers), so the bag has every judged
    topic from the run's start and the judge every ZMP sample. Without that wait (`start_waits` False, as before
    2026-12-18) the bag begins after the first steps (5351 of 6000 ZMP samples judged in one quiet bench run), and
    metrics.json's warnings now say from when each judged topic was judged."""
    from fault_injection import walk_scenario

    from centauro_payload_walk.cli.process_graph import ProcessGraph
    from centauro_payload_walk.graph_parameters import graph_starts

    scenario = tmp_path / "walk.yaml"
    duration_s = 10.0  # longer than the delay: without the wait the bag has the run's end, not its start
    scenario.write_text(yaml.safe_dump(walk_scenario(duration_s)))
    bag, judged = tmp_path / "bag", tmp_path / "judged"
    late = tmp_path / "late_bag_recorder"
    recorder = Path(sys.executable).parent / "bag_recorder"
    late.write_text(f"#!/bin/sh\nsleep {RECORDER_DELAY_S}\nexec {recorder} \"$@\"\n")
    late.chmod(0o755)
    starts = []
    for start in graph_starts(str(scenario), "reactive", bag_path=str(bag), results_dir=str(judged)):
        if start.name == "bag_recorder":
            start = replace(start, executable=str(late))
        if start.name == "sim_bridge" and not start_waits:
            start = replace(start, parameters={**start.parameters, "startup_readers": ""})
        starts.append(start)
    with ProcessGraph(starts, quiet=True) as graph:
        started = time.monotonic()
        while "scenario_driver" not in graph.dead():
            assert time.monotonic() - started < 240, "the scenario driver did not finish"
            time.sleep(0.2)
    metrics = _metrics(judged)
    assert metrics is not None and graph.exit_codes["scenario_driver"] == 0
    samples = metrics["zmp_violation"].get("samples", 0)
    if start_waits:
        assert metrics["warnings"] == [], metrics["warnings"]  # no judged topic begins late, the bag reached the end
        # a late start loses its share of the 200 samples a second; losses on the way, a few in a thousand at load ~10
        assert samples >= 0.95 * duration_s * 200, samples
    else:
        late_zmp = [w for w in metrics["warnings"] if w.startswith("the run's start is not judged: ")
                    and f"{topic_name('gt_zmp')} from " in w]
        assert samples < 0.95 * duration_s * 200 and len(late_zmp) == 1, (samples, metrics["warnings"])
