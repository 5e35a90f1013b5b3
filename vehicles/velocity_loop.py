"""Two-axis velocity loop: command filter + one sliding-mode controller per axis."""

from __future__ import annotations

from vehicles.command_filter import CommandFilter
from vehicles.rbf import RbfFeatures
from vehicles.sliding_mode import AdaptiveQuantizedSlidingMode, BaselineSlidingMode, SlidingModeGains

CONTROLLERS = ("proposed", "baseline")
AxisController = AdaptiveQuantizedSlidingMode | BaselineSlidingMode


class VelocityLoop:
    def __init__(self, controller: str, gains: SlidingModeGains, features: RbfFeatures,
                 filter_time_constant_s: float) -> None:
        self._make = (controller, gains, features)
        self.saturated = False
        self.reset()
        self.filter = CommandFilter(filter_time_constant_s)
        self.reference: tuple[float, float] = (0.0, 0.0)

    def reset(self) -> None:
        """Start the axes afresh (integrals, adaptive estimates), as after re-arming."""
        controller, gains, features = self._make
        self.axes: tuple[AxisController, AxisController]
        if controller == "proposed":
            self.axes = (AdaptiveQuantizedSlidingMode(gains, features), AdaptiveQuantizedSlidingMode(gains, features))
        elif controller == "baseline":
            self.axes = (BaselineSlidingMode(gains), BaselineSlidingMode(gains))
        else:
            raise ValueError(f"unknown controller {controller!r}; expected one of {', '.join(CONTROLLERS)}")

    def set_gains(self, gains: SlidingModeGains) -> None:
        """New gains for both axes, their integrals and estimates kept (and for a later :meth:`reset`)."""
        controller, _, features = self._make
        self._make = (controller, gains, features)
        for axis in self.axes:
            axis.set_gains(gains)

    def step(self, velocity: tuple[float, float], command: tuple[float, float], input_gain: float,
             dt_s: float) -> tuple[float, float]:
        """Virtual forces (N) along x and y for the measured horizontal velocity.

        While :attr:`saturated` (the last output did not fit the actuators) the
        integral terms are held: conditional-integration anti-windup."""
        (cx, cy), (rx, ry) = self.filter.step(command, dt_s)
        self.reference = (cx, cy)
        integrate = not self.saturated
        return (
            self.axes[0].step(velocity[0], cx, rx, input_gain, dt_s, integrate),
            self.axes[1].step(velocity[1], cy, ry, input_gain, dt_s, integrate),
        )
