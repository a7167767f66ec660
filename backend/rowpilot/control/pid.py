"""P and PI controllers in the paper's form (§3.3, §3.4): u = Kc·(e + Ki·∫e dt).

With the paper's settings Kc = −2 and Ki = 0.5 s⁻¹ the integral acts in the same sense as the
proportional part (Ki is the reciprocal of the integral time), and a positive error (the robot
left of the path, or heading left of it) gives a negative, right-turning command.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class PIController:
    """A PI controller with clamped output and conditional integration (anti-windup).

    Attributes:
        kc: controller gain Kc.
        ki: integration gain Ki in 1/s.
        limit: output magnitude limit.
        integrate_within: integrate only while |e| is below this (conditional integration:
            the integral removes steady offsets, it should not wind up during transients).
        integral: the running ∫e dt.
    """

    kc: float
    ki: float
    limit: float = float("inf")
    integrate_within: float = float("inf")
    integral: float = 0.0

    def update(self, error: float, dt_s: float) -> float:
        """One control step; returns the clamped output."""
        if abs(error) >= self.integrate_within:
            u = self.kc * (error + self.ki * self.integral)
            return max(-self.limit, min(self.limit, u))
        trial = self.integral + error * dt_s
        u = self.kc * (error + self.ki * trial)
        if -self.limit <= u <= self.limit:
            self.integral = trial
            return u
        # Saturated: keep the integral unless integrating would pull the output back inside.
        u_held = self.kc * (error + self.ki * self.integral)
        if abs(u_held) > abs(u):
            self.integral = trial
        u = self.kc * (error + self.ki * self.integral)
        return max(-self.limit, min(self.limit, u))

    def reset(self) -> None:
        """Forget the integral."""
        self.integral = 0.0


@dataclass(slots=True)
class PController:
    """A proportional controller u = Kc·e with clamped output."""

    kc: float
    limit: float = float("inf")

    def update(self, error: float, dt_s: float = 0.0) -> float:
        """One control step; returns the clamped output."""
        u = self.kc * error
        return max(-self.limit, min(self.limit, u))

    def reset(self) -> None:
        """Nothing to forget; present so P and PI are interchangeable."""
