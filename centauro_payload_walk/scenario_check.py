"""Is the running world the scenario's? What the simulator and the planner report, compared with what the scenario
and the mode say they must be, so a run whose world differs is never judged silently (ROS-free).

The scenario driver feeds it the parameters of sim_bridge (payload, terrain) and com_planner (mode, terrain,
planner overrides), read over their parameter services, and the simulator's ground-truth payload; the verdict goes
into metrics.json as `scenario_applied` with `scenario_mismatches`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from centauro_payload_walk.scenario import Scenario

CHECKED_NODES = ("sim_bridge", "com_planner")
PAYLOAD_PARAMETERS = ("payload_mass_left", "payload_mass_right")
_TOLERANCE = 1e-9


class ScenarioCheck:
    """Collects mismatches; each `observe_*` returns the ones it found new (to log them once)."""

    def __init__(self, scenario: Scenario, mode: str, settle_s: float = 1.0) -> None:
        self.scenario = scenario
        self.mode = mode
        self._settle_s = settle_s  # after a scheduled payload change, the previous masses are still accepted
        self._expected = scenario.node_parameters(reactive=mode == "reactive")
        self._mismatches: dict[str, str] = {}  # first mismatch per parameter / topic
        self._read: set[str] = set()
        self._payload_seen = False

    def parameter_names(self, node: str) -> list[str]:
        """The parameters of `node` that the scenario and the mode set."""
        return sorted(self._expected[node])

    def observe_parameters(self, node: str, values: Mapping[str, object], t_s: float) -> list[str]:
        """Parameters of `node` as read at sim time `t_s` (read at start and again while running)."""
        self._read.add(node)
        found = []
        for name, value in values.items():
            if name in PAYLOAD_PARAMETERS:
                index = PAYLOAD_PARAMETERS.index(name)
                allowed = [payload[index] for payload in self._payloads_at(t_s)]
            elif name in self._expected[node]:
                allowed = [self._expected[node][name]]
            else:
                continue
            if not any(_same(value, a) for a in allowed):
                found += self._add(f"{node}.{name}", f"t={t_s:.2f} s: /{node} {name} = {value!r}, but {self._says()} "
                                                     f"{allowed[0]!r}")
        return found

    def observe_payload(self, t_s: float, left_kg: float, right_kg: float) -> list[str]:
        """The simulator's ground-truth hand masses at sim time `t_s`."""
        self._payload_seen = True
        allowed = self._payloads_at(t_s)
        if any(_same(left_kg, a[0]) and _same(right_kg, a[1]) for a in allowed):
            return []
        return self._add("payload", f"t={t_s:.2f} s: the simulated payload is ({left_kg:g}, {right_kg:g}) kg, but "
                                    f"{self._says()} ({allowed[0][0]:g}, {allowed[0][1]:g}) kg")

    def problems(self) -> list[str]:
        """What differed, and what was never seen (then the run is not known to be the scenario's either)."""
        problems = list(self._mismatches.values())
        problems += [f"/{node}'s parameters were never read" for node in CHECKED_NODES if node not in self._read]
        if not self._payload_seen:
            problems.append("no ground-truth payload was received from the simulator")
        return problems

    def result(self) -> dict[str, object]:
        """For metrics.json: `scenario_applied` (true only if all was seen and matched), `scenario_mismatches`."""
        problems = self.problems()
        return {"scenario_applied": not problems, "scenario_mismatches": problems}

    def _payloads_at(self, t_s: float) -> list[tuple[float, float]]:
        return [self.scenario.payload_at(t_s), self.scenario.payload_at(max(0.0, t_s - self._settle_s))]

    def _says(self) -> str:
        return f"scenario {self.scenario.name} ({self.mode}) says"

    def _add(self, key: str, message: str) -> list[str]:
        if key in self._mismatches:
            return []
        self._mismatches[key] = message
        return [message]


def _same(value: object, expected: object) -> bool:
    if isinstance(expected, bool) or isinstance(value, bool):
        return value is expected
    if isinstance(expected, (int, float)) and isinstance(value, (int, float)):
        return math.isclose(value, expected, rel_tol=0.0, abs_tol=_TOLERANCE)
    return value == expected
