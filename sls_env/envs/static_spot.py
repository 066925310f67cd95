"""StaticSpot-v0: the paper's static beam on its 1200-particle PA12 bed."""

from ..tasks.static_spot import StaticSpotTask
from .base import SinterEnv, SinterVectorEnv

_DOC = """
    ## Description
    The paper's scene (Yaagoubi et al.'s DEM model of PA12): a 3 mm × 1 mm bed of 1200
    particles of 25 µm, preheated to 170 °C in a 170 °C chamber, under a static top-hat
    beam of 200 µm radius at (1.5, 0.5) mm. Its physics is the calibrated paper scene:
    a constant 1.7 W for 6 ms reads ≈ 316 °C at the beam centre. The controller must
    bring the particles inside the beam (the targets) into the sintering window
    180–300 °C fast and hold them there without overheating.

    ## Action Space
    `Box(-1, 1, (1,), float32)`: the laser power for the next control interval is
    `max_power_w * (a + 1) / 2`, with `a` clipped to [−1, 1]. NaN or infinite actions
    raise `ValueError`; the env stays usable.

    ## Observation Space
    `Box(float32)`, every entry bounded, with θ = (T − 240 °C) / 60 K clipped to [−2, 6]
    (the window is θ ∈ [−1, 1]):
    - 0–48: a 7 × 7 thermal-camera patch around the beam spanning ±1.5 beam radii (θ of
      the nearest particle to each sample; row 0 is the +y side);
    - 49: last applied power / max_power_w, in [0, 1];
    - 50: share of the episode left, in [0, 1];
    - 51: share of targets inside the window, in [0, 1];
    - 52: share of targets not yet sintered (never reached 180 °C), in [0, 1];
    - 53: θ of the hottest target.

    ## Rewards
    Per step, in [−2.55, 1] with the default weights (keyword `reward_weights`, see
    `sls_env.tasks.reward.RewardWeights`): `window` × share of targets in the window
    − `overheat` × share above 300 °C − `unsintered` × share still below 180 °C −
    `energy` × power share. `info["reward_terms"]` holds each signed term.

    ## Starting State
    Every particle at `preheat_c` + U(−2, 2) K (one draw per episode) + N(0, 0.5 K)
    per particle (clipped at 3σ): the only randomness of the task.

    ## Episode End
    Never terminated; truncated after `episode_time` seconds (default 50 ms, 50 steps).
    The last step's info holds `sintered_without_degradation`, `degraded_fraction` and
    `energy_delivered_j`.

    ## Arguments
    - `max_power_w` (2.0 W), `control_dt` (1e-3 s of physical time per step),
      `episode_time` (50e-3 s), `preheat_c` (170 °C, allowed 20–179 °C),
      `render_mode` (None or "rgb_array"), `reward_weights` (dict or RewardWeights),
      `max_episode_steps` (overrides `episode_time`), `fidelity` ("fast", the
      default: one RKL2 super-step per control step; "balanced", "reference": the
      presets of docs/accuracy.md; None: the first versions' substepped Euler),
      `integration_step_s` (the longest temperature step; by default the preset's,
      2.5e-4 s with `fidelity=None`).
    Every `info` holds `time_s`, `laser_power_w`, `center_temperature_c`,
    `max_temperature_c`, `window_fraction` and `reward_terms`.

    ## Version History
    - v0: initial release.
"""


class StaticSpotEnv(SinterEnv):
    __doc__ = "Hold the paper's static laser spot inside the PA12 sintering window.\n" + _DOC
    task_class = StaticSpotTask


class StaticSpotVectorEnv(SinterVectorEnv):
    __doc__ = "StaticSpot-v0 natively batched: `num_envs` episodes on one shared bed.\n" + _DOC
    task_class = StaticSpotTask
