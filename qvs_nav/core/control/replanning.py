"""When tracking is lost: re-plan from the current view, a bounded number of times, waiting
between a failed re-plan and the next. The servo_controller node and the offline runner both
follow this policy; time is an argument (seconds)."""

from enum import StrEnum


class Replan(StrEnum):
    """What to do on a frame whose interest set is lost."""

    NOW = "now"  # ask for a path from the current view (the attempt is counted)
    WAIT = "wait"  # a re-plan is pending, or the last failed and its retry time is not yet here
    GIVE_UP = "give up"  # no attempt left (or no planner): stay stopped, lost


class ReplanPolicy:
    """At most `max_replans` re-plans per request, `interval` seconds after a failed one."""

    def __init__(self, max_replans: int, interval: float):
        self.max_replans, self.interval = max_replans, interval
        self.replans = 0  # attempts made for the current request
        self.pending = False  # an attempt has been asked for and has not answered
        self.retry_at = -float("inf")

    def on_lost(self, t: float, planner_ready: bool = True) -> Replan:
        """The decision for a lost frame at time t; NOW counts the attempt and makes it pending."""
        if self.pending or t < self.retry_at:
            return Replan.WAIT
        if self.replans >= self.max_replans or not planner_ready:
            return Replan.GIVE_UP
        self.replans += 1
        self.pending = True
        return Replan.NOW

    def failed(self, t: float) -> None:
        """The pending attempt gave no path: the next may come `interval` after t."""
        self.pending, self.retry_at = False, t + self.interval

    def succeeded(self) -> None:
        """The pending attempt's path is in use."""
        self.pending, self.retry_at = False, -float("inf")

    def new_request(self) -> None:
        """A path asked for from outside (not a re-plan): its attempts start from zero."""
        self.replans, self.pending, self.retry_at = 0, False, -float("inf")
