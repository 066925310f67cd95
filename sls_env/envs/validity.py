"""A warning, once per episode, when an episode runs far outside what its scene was
validated on: a commanded power above the task's validated maximum, or a particle above
:data:`MODEL_LIMIT_C`. The numbers go on as computed (the env never stops nor clips for
it); the warning says they no longer describe PA12.

What each scene is validated on is its env's "Validated Range" section. The bounds:

- power: the task's default ``max_power_w``, the top of the range its episodes, tests
  and tuned baselines run at (2 W on the calibrated paper bed, whose calibration is at
  0.6–1.7 W; 30 W on LayerScan's physical bed, whose checks run hatches at 10–20 W);
- temperature: :data:`MODEL_LIMIT_C`.
"""

from __future__ import annotations

import warnings

import numpy as np

DECOMPOSITION_C = 600.0
"""Where PA12 decomposes within an episode, °C: in N₂ its rate is k = A·exp(−Ea/RT) with
Ea ≈ 246.5 kJ/mol and log₁₀ A ≈ 14.7 (A in s⁻¹; China Plastics 2016, 30(5):13), 0.011 s⁻¹
at 500 °C and 0.9 s⁻¹ here, so that a particle this hot loses mass in milliseconds, which
the model neither removes nor charges latent heat for."""

MODEL_LIMIT_C = 3000.0
"""The hottest particle the envs accept without a warning, °C: five times past PA12's
decomposition (:data:`DECOMPOSITION_C`), where no property of the model is anything but
extrapolated. It lies above what the tasks reach at their default powers, so that an
agent's ordinary overshoot (which the reward charges as degradation) stays quiet: full
power held for a whole hard episode peaks at 1.9e3 °C on the calibrated bed and 0.9e3 °C
on LayerScan's."""


class OutsideValidatedRangeWarning(UserWarning):
    """An episode ran far outside the range its scene was validated on; its temperatures
    there describe no material. Raised at most once per episode; filter it by this class
    (``warnings.simplefilter("error", OutsideValidatedRangeWarning)`` makes it an error)."""


class RangeWatch:
    """Which of ``members`` episodes have been warned about, and the check of each step."""

    def __init__(self, task, members: int) -> None:
        self.task_name = task.name
        self.max_power_w = float(task.default_max_power_w)
        self.power_limit_w = self.max_power_w * (1.0 + 1e-12)  # the top of the action range is inside
        self.warned = np.zeros(members, dtype=bool)

    def restart(self, members: np.ndarray | None = None) -> None:
        """New episodes for ``members`` (a mask; None: all): each may warn once again."""
        if members is None:
            self.warned[:] = False
        else:
            self.warned[members] = False

    def check_one(self, power_w: float, hottest_c: float) -> None:
        """:meth:`check` for a single env's episode, on plain floats: the env's step is tens
        of microseconds, and array operations here would add several per cent to it."""
        too_strong, too_hot = power_w > self.power_limit_w, hottest_c > MODEL_LIMIT_C
        if (too_strong or too_hot) and not self.warned[0]:
            self.warned[0] = True
            self._warn(too_strong, too_hot)

    def check(self, power_w: np.ndarray, hottest_c: np.ndarray) -> None:
        """Warn for each episode not yet warned whose commanded power (W, ``(B,)``) or
        hottest particle (°C, ``(B,)``) of this step lies outside the validated range."""
        if power_w.max() <= self.power_limit_w and hottest_c.max() <= MODEL_LIMIT_C:
            return
        too_strong, too_hot = power_w > self.power_limit_w, hottest_c > MODEL_LIMIT_C
        fresh = (too_strong | too_hot) & ~self.warned
        if fresh.any():
            self.warned |= fresh
            self._warn((too_strong & fresh).any(), (too_hot & fresh).any())

    def _warn(self, too_strong, too_hot):
        # no number that changes from step to step: Python's default filter then shows
        # the warning once per place in the code rather than once per episode
        reasons = []
        if too_strong:
            reasons.append(f"a commanded power above the {self.max_power_w:g} W it is validated to")
        if too_hot:
            reasons.append(f"a particle above {MODEL_LIMIT_C:g} °C, far past PA12's decomposition "
                           f"(≈ {DECOMPOSITION_C:g} °C)")
        warnings.warn(
            f"{self.task_name}: an episode runs far outside its validated range ({' and '.join(reasons)}); its "
            "temperatures no longer describe PA12 (warned once per episode)", OutsideValidatedRangeWarning,
            stacklevel=4)
