"""The crawl gait schedule LF -> RH -> RF -> LH (paper Sec. II), as immutable states and transitions (ROS-free).

The paper's order is a forward crawl: on each side the hind leg lifts just before the front one (LH, then LF;
RH, then RF), so a hind foot steps up behind its front foot and the front foot then steps away. Walking backwards
in that order each front foot steps back under the body right after its hind foot stepped away; with test-1's
payload the robot tipped over the front swings' diagonal and fell (headless, reactive at 22.1 s, nominal at 9.9 s).
Backwards the gait uses the order with front and hind swapped, LH -> RF -> RH -> LF (`BACKWARD_CRAWL_ORDER`): on
each side the front leg lifts just before the hind one, the forward crawl run in reverse (docs/tracking_history.md,
"Walking backwards").

Each stride is one leg's swing phase (t_s) followed by a four-feet contact phase (t_c). Walking starts from standing
with a contact phase (the MPC shifts the CoM over the first support triangle before the first lift-off) and stops
at the next planned lift-off once the command is zero or stale, so the robot always comes to rest on four feet.
Times derive from the configuration in use, so a new t_s / t_c applies from the next phase boundary on.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from centauro_payload_walk.errors import InputError

CRAWL_ORDER = ("lf", "rh", "rf", "lh")
BACKWARD_CRAWL_ORDER = ("lh", "rf", "rh", "lf")


@dataclass(frozen=True)
class SwingPhase:
    leg: str
    liftoff_s: float
    touchdown_s: float


@dataclass(frozen=True)
class GaitState:
    """Standing or walking; the swing in progress; when the current (or last) four-feet phase began."""

    walking: bool = False
    started_s: float = 0.0  # when walking (last) started
    next_leg_index: int = 0  # into order
    contact_start_s: float = 0.0
    swing: SwingPhase | None = None
    order: tuple[str, ...] = CRAWL_ORDER
    last_leg: str | None = None  # the leg that lifted last since walking started (None: none yet)

    def __post_init__(self) -> None:
        if sorted(self.order) != sorted(CRAWL_ORDER) or not 0 <= self.next_leg_index < len(self.order):
            raise InputError(f"order must be the four legs once each, got {self.order} (next {self.next_leg_index})")
        if self.last_leg is not None and self.last_leg not in CRAWL_ORDER:
            raise InputError(f"last_leg must be a leg or None, got {self.last_leg!r}")

    @property
    def next_leg(self) -> str:
        return self.order[self.next_leg_index]

    def in_order(self, order: tuple[str, ...], next_leg: str) -> GaitState:
        """The same state, the crawl going on in `order` with `next_leg` (e.g. the command reversed)."""
        return replace(self, order=order, next_leg_index=order.index(next_leg))

    def next_liftoff_s(self, t_swing_s: float, t_contact_s: float) -> float | None:
        """When the next leg lifts if walking continues (None when standing)."""
        if not self.walking:
            return None
        if self.swing is not None:
            return self.swing.touchdown_s + t_contact_s
        return self.contact_start_s + t_contact_s

    def started(self, time_s: float) -> GaitState:
        """Begin walking from standing with a four-feet contact phase at `time_s`."""
        return replace(self, walking=True, started_s=time_s, contact_start_s=time_s, last_leg=None)

    def stopped(self) -> GaitState:
        return replace(self, walking=False)

    def lifted(self, liftoff_s: float, t_swing_s: float) -> GaitState:
        """The next leg lifts off at `liftoff_s`."""
        swing = SwingPhase(self.next_leg, liftoff_s, liftoff_s + t_swing_s)
        return replace(self, swing=swing, next_leg_index=(self.next_leg_index + 1) % len(self.order),
                       last_leg=self.next_leg)

    def landing(self, leg: str, liftoff_s: float, touchdown_s: float) -> GaitState:
        """Standing, but `leg` is still in the air (a restart mid-swing) and lands at `touchdown_s`; the crawl
        goes on with the leg after it."""
        index = self.order.index(leg)
        return replace(self, walking=False, swing=SwingPhase(leg, liftoff_s, touchdown_s),
                       next_leg_index=(index + 1) % len(self.order), contact_start_s=liftoff_s, last_leg=leg)

    def touched_down(self) -> GaitState:
        """The swinging leg lands; a four-feet contact phase begins."""
        assert self.swing is not None
        return replace(self, swing=None, contact_start_s=self.swing.touchdown_s)

    def upcoming_swings(
        self, t_swing_s: float, t_contact_s: float, until_s: float, keep_walking: bool
    ) -> list[SwingPhase]:
        """The swing in progress, then (if `keep_walking`) every planned swing lifting off before `until_s`."""
        swings = [self.swing] if self.swing is not None else []
        liftoff = self.next_liftoff_s(t_swing_s, t_contact_s)
        if not keep_walking or liftoff is None:
            return swings
        index = self.next_leg_index
        while liftoff <= until_s + 1e-9:
            swings.append(SwingPhase(self.order[index], liftoff, liftoff + t_swing_s))
            index = (index + 1) % len(self.order)
            liftoff += t_swing_s + t_contact_s
        return swings
