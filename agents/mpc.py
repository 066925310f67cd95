"""Model-predictive control of the laser power on the engine's own linear thermal model.

Every control step, for every batch member, a quadratic programme over the next H
control steps is solved with OSQP and its first power is applied (receding horizon):

    minimise    Σ_t (w_z z_t² + v_z z_t)  +  Σ_k (w_σ σ_k² + v_σ σ_k)  +  ε Σ_k p_k  +  ½ r Σ_k p_k²
    over        p_k ∈ [0, 1]  (commanded power / max_power_w, one per step k < H),
                σ_k ≥ 0, z_t ≥ 0
    subject to  T̂_m,i(p) − σ_k(m) ≤ T_high − hot margin       every substep end m, particle i near the beam path
                T̂_m_t,t(p) + z_t ≥ T_low + sinter margin      target t not yet sintered

with (T_low, T_high) the task's window (PA12's 180–300 °C; 198–300 °C on LayerScan, whose
targets must melt through) and T̂ = free + gain·p the prediction of :class:`~sls_agents.linear_model.LinearThermalModel`
(affine in the powers; see :mod:`sls_agents.linear_model`). The hot slacks σ make the
limit soft, so the programme is always feasible, at a price (v_σ per K) no shortfall
can outbid. m_t is the first substep end at which full power from now on could
sinter target t (or, if none can, the one where it comes closest): asked for later,
every plan would put the heating off to its last steps, where less of it leaks away,
and the receding horizon, which applies only first steps, would never heat. A target
once sintered (T_low reached) drops out: the window's lower edge is met once, so heat
spent on it afterwards is waste.

Two agents act through the repository's agent interface (``reset(num_envs)``,
``act(observations) -> (B, 1)`` actions, :meth:`MPCAgent.from_env`; ``privileged`` and
``learned = False`` say what they are):

- :class:`PrivilegedMPCAgent` reads the true temperatures, the episode's true parameters
  and which targets have sintered from the env's read-only ``physics`` view: the best
  this model-based controller can do, a reference for the others, not a deployable
  controller.
- :class:`ObservedMPCAgent` sees only the observation and the task's geometry (its
  docstring says exactly what), and plans on the nominal model from a state it
  estimates with a Luenberger observer and a local laser gain it estimates on-line.
"""

from dataclasses import dataclass, fields

import numpy as np
import osqp
import scipy.sparse as sp

from sls_env.dem.units import ZERO_CELSIUS_K, celsius_to_kelvin
from sls_env.dem.validation import require_non_negative, require_positive
from sls_env.envs.base import power_to_action
from sls_env.tasks.observation import (
    MAX_SENSOR_DELAY_STEPS,
    PATCH_SAMPLES,
    THETA_CENTER_C,
    THETA_HIGH,
    THETA_LOW,
    THETA_SCALE_K,
    UNSINTERED_SHARE,
)

from .linear_model import HorizonResponse, LinearThermalModel


WORKING_BAND_K = 3.0
"""Hot rows within this much of the limit under the warm start enter the first round
of the programme, K (see :class:`_Programme`)."""

VIOLATION_TOLERANCE_K = 0.01
"""A left-out hot row the solution exceeds by more than this is added for the next
round, K: far below the model's own error (0.02 K a step)."""

BINDING_BAND_K = 0.5
"""Hot rows within this much of their bound at the solution are handed to the next
step's programme as its first working rows, K."""

KEY_STRIDE = 1 << 24
"""Hot rows are keyed particle × KEY_STRIDE + substep since the episode's start: more
substeps than any episode has (a 100 ms scan at 1 ms has 400)."""

ROWS_ADDED_PER_STEP = 2
"""Hot rows added per control step and round: the most violated, since a handful bind
and adding every violated row brings back the hundreds that slow ADMM."""

MAX_GENERATION_ROUNDS = 12
"""Rounds of row generation before the last solution is taken as it is."""


@dataclass(frozen=True)
class MPCSettings:
    """The controller's tuning, each with its unit.

    ``horizon_steps`` control steps ahead (8 ms at the envs' 1 ms: longer than the
    ≈ 2.5 ms a moving beam takes to pass a particle, short next to the ≈ 8 ms a heated
    particle takes to share its heat with its neighbours, C/G, so later steps add little).
    ``hot_margin_k`` below the task's T_high (300 °C) is the predicted peak allowed;
    ``sinter_margin_k`` above its T_low (180 °C, 198 °C on LayerScan) the temperature a
    target is asked to reach. ``guard_m`` widens the
    beam's reach for the constrained particles: heat a particle takes from a lit
    neighbour. The weights of the module docstring's objective, in units of one
    target's squared kelvin of shortfall: ``shortfall_quadratic`` w_z (per K²) and
    ``shortfall_linear`` v_z (per K) of a target's shortfall; ``overheat_quadratic`` w_σ
    and ``overheat_linear`` v_σ of a step's excess over the hot limit, large enough that
    no shortfall pays for a kelvin of it; ``energy`` ε per control step at full power,
    small: it only decides between plans that sinter alike; ``regularisation`` r keeps
    the programme strictly convex, so that its solution is unique. ``solver_tolerance``
    is OSQP's absolute and relative tolerance, ``solver_max_iterations`` its iteration
    cap per solve (polishing then makes the solution exact on its active set).
    """

    horizon_steps: int = 8
    hot_margin_k: float = 4.0
    sinter_margin_k: float = 2.0
    guard_m: float = 100e-6
    shortfall_quadratic: float = 1.0
    shortfall_linear: float = 1.0
    overheat_quadratic: float = 1e3
    overheat_linear: float = 1e4
    energy: float = 0.05
    regularisation: float = 1e-3
    solver_tolerance: float = 1e-4
    solver_max_iterations: int = 4000

    def __post_init__(self):
        if int(self.horizon_steps) != self.horizon_steps or self.horizon_steps < 1:
            raise ValueError(f"horizon_steps must be a positive integer number of control steps, got {self.horizon_steps!r}")
        require_non_negative("hot_margin_k", self.hot_margin_k, "K")
        require_non_negative("sinter_margin_k", self.sinter_margin_k, "K")
        require_non_negative("guard_m", self.guard_m, "m")
        for name in ("shortfall_quadratic", "shortfall_linear", "overheat_quadratic", "overheat_linear", "energy"):
            require_non_negative(name, getattr(self, name))
        require_positive("regularisation", self.regularisation)
        require_positive("solver_tolerance", self.solver_tolerance)
        if int(self.solver_max_iterations) != self.solver_max_iterations or self.solver_max_iterations < 1:
            raise ValueError(f"solver_max_iterations must be a positive integer, got {self.solver_max_iterations!r}")

    def replace(self, **changes):
        unknown = set(changes) - {field.name for field in fields(self)}
        if unknown:
            raise ValueError(f"unknown MPC setting(s) {sorted(unknown)}; known: {[field.name for field in fields(self)]}")
        return type(self)(**{**{field.name: getattr(self, field.name) for field in fields(self)}, **changes})


@dataclass
class PlanResult:
    """One solved horizon: ``power_w`` ``(H,)`` commanded powers, ``status`` OSQP's word
    for the solve, ``solve_time_s`` OSQP's own setup and solve time, the programme's size
    and the largest predicted temperature of the constrained particles under the plan."""

    power_w: np.ndarray
    status: str
    solve_time_s: float
    variables: int
    constraints: int
    hottest_k: float
    binding_keys: np.ndarray = None


class HorizonQP:
    """Assembles and solves the programme of the module docstring for one horizon."""

    def __init__(self, settings):
        self.settings = settings

    def solve(self, response, max_power_w, hot_rows, target_rows, hot_limit_k, sinter_goal_k, previous_share=None,
              hot_response=None, first_substep=0, binding_hint=None):
        """Powers for one member. ``response`` a :class:`~sls_agents.linear_model.HorizonResponse`;
        ``hot_rows`` and ``target_rows`` boolean masks over its rows (the particles held
        under ``hot_limit_k``, the unsintered targets pushed to ``sinter_goal_k``, K);
        ``previous_share`` the last plan's shares, for a warm start. ``hot_response``, if
        given, replaces ``response`` for the hot constraints (a pessimistic prediction).
        ``first_substep`` is the episode's index of the horizon's first substep, and
        ``binding_hint`` the last plan's :attr:`PlanResult.binding_keys`: the rows that
        bound then start the row generation now, the receding horizon's best guess."""
        settings = self.settings
        samples, _, horizon = response.gain_k_w.shape
        substeps = response.substeps
        step_of = np.arange(samples) // substeps
        hot = response if hot_response is None else hot_response
        hot_free = hot.free_k[:, hot_rows]
        hot_gain = hot.gain_k_w[:, hot_rows] * max_power_w
        # a row that full power on every step cannot bring to the limit can never bind
        binding = hot_free + hot_gain.sum(axis=2) > hot_limit_k
        hot_m, hot_r = np.nonzero(binding)
        target_free = response.free_k[:, target_rows]
        target_gain = response.gain_k_w[:, target_rows] * max_power_w
        target_m, target_t = _sintering_samples(target_free, target_gain.sum(axis=2), sinter_goal_k)
        # a hot row's key: its particle and its substep counted from the episode's start
        keys = response.rows[hot_rows][hot_r] * KEY_STRIDE + first_substep + hot_m
        # a particle already bound above the limit with the laser off may take no more
        # heat (bound 0, not negative): its unavoidable excess must not set σ_k, which
        # would let every other particle of that step exceed the limit as far for free
        problem = _Programme(
            settings, horizon,
            hot_gain[hot_m, hot_r], np.maximum(hot_limit_k - hot_free[hot_m, hot_r], 0.0), step_of[hot_m],
            target_gain[target_m, target_t], sinter_goal_k - target_free[target_m, target_t],
            hint=None if binding_hint is None else np.isin(keys, binding_hint),
        )
        start = None
        if previous_share is not None:
            start = np.concatenate([previous_share[1:], previous_share[-1:]])[:horizon]
            start = np.pad(start, (0, horizon - len(start)), mode="edge")
        shares, status, solve_time_s, constraints, binding = problem.solve(start)
        predicted_hot = hot_free + hot_gain @ shares
        return PlanResult(
            power_w=shares * max_power_w, status=status, solve_time_s=solve_time_s,
            variables=problem.variables, constraints=constraints,
            hottest_k=float(predicted_hot.max(initial=-np.inf)), binding_keys=keys[binding],
        )


class _Programme:
    """The QP of one horizon in shares p ∈ [0, 1]: hot rows ``hot_gain·p − σ_step ≤
    hot_bound`` (K; ``hot_gain`` K per unit share) and shortfall rows ``target_gain·p + z
    ≥ target_bound``.

    The hot rows are many (every constrained particle at every substep end, a few
    hundred on a scan) and nearly parallel, which slows OSQP's ADMM to about a thousand
    iterations; only a handful ever bind. So they are generated as needed: solve with
    those the warm start brings within WORKING_BAND_K of the limit (at most
    ROWS_ADDED_PER_STEP per step, at least the hottest of each), add the rows the
    solution violates most by more than VIOLATION_TOLERANCE_K, solve again, until none
    is violated. Each round is a
    programme of tens of rows; the answer is the full programme's, since the rows left
    out hold at it."""

    def __init__(self, settings, horizon, hot_gain, hot_bound, hot_step, target_gain, target_bound, hint=None):
        self.settings = settings
        self.hint = np.zeros(len(hot_bound), dtype=bool) if hint is None else hint
        self.horizon = horizon
        self.hot_gain, self.hot_bound, self.hot_step = hot_gain, hot_bound, hot_step
        self.target_gain, self.target_bound = target_gain, target_bound
        self.variables = 2 * horizon + len(target_bound)

    def solve(self, start):
        """``(shares, status, OSQP's time in s, rows in the last round, binding rows)``,
        the last a mask of the hot rows within BINDING_BAND_K of their bound."""
        horizon = self.horizon
        guess = np.full(horizon, 1.0) if start is None else np.clip(start, 0.0, 1.0)
        working = self.hint.copy()
        # the first round: rows near their limit under the warm start (full power without
        # one), at least the nearest of each step, so the first solution cannot run away
        working |= self._nearest(self.hot_gain @ guess - self.hot_bound, working, -WORKING_BAND_K)
        total_s, warm = 0.0, np.clip(start, 0.0, 1.0) if start is not None else np.zeros(horizon)
        for _ in range(MAX_GENERATION_ROUNDS):
            solution, status, time_s, constraints = self._solve_rows(np.flatnonzero(working), warm)
            total_s += time_s
            if solution is None:
                # no usable answer: the laser off is the one action that cannot degrade the bed
                return np.zeros(horizon), f"{status} (laser off)", total_s, constraints, np.zeros_like(working)
            shares = np.clip(solution[:horizon], 0.0, 1.0)
            slack = solution[horizon:2 * horizon]
            excess = self.hot_gain @ shares - slack[self.hot_step] - self.hot_bound
            added = self._nearest(excess, working, VIOLATION_TOLERANCE_K)
            if not added.any():
                return shares, status, total_s, constraints, excess > -BINDING_BAND_K
            working |= added
            warm = shares
        return (shares, f"{status} (rows still violated after {MAX_GENERATION_ROUNDS} rounds)", total_s, constraints,
                excess > -BINDING_BAND_K)

    def _nearest(self, excess, working, threshold):
        """Rows not yet worked with whose ``excess`` over their bound exceeds
        ``threshold``: the ROWS_ADDED_PER_STEP largest of each step (with a negative
        threshold, at least the largest of each step whatever its excess)."""
        chosen = np.zeros(len(excess), dtype=bool)
        if not len(excess):
            return chosen
        candidates = np.flatnonzero(~working)
        order = candidates[np.lexsort((-excess[candidates], self.hot_step[candidates]))]
        step = self.hot_step[order]
        rank = np.arange(len(order)) - np.searchsorted(step, step)  # position within its step
        take = rank < ROWS_ADDED_PER_STEP
        take &= (excess[order] > threshold) | ((threshold < 0.0) & (rank == 0))
        chosen[order[take]] = True
        return chosen

    def _solve_rows(self, hot, warm):
        settings, horizon = self.settings, self.horizon
        shortfalls = len(self.target_bound)
        count = self.variables
        hot_count = len(hot)
        gain = np.vstack([self.hot_gain[hot], self.target_gain])
        rows = len(gain)
        # A = [I; [gain | slack columns]] in coordinates, built in one go (scipy's block
        # stacking costs more than the solve on programmes this small)
        dense_rows = count + np.repeat(np.arange(rows), horizon)
        dense_cols = np.tile(np.arange(horizon), rows)
        slack_cols = np.concatenate([horizon + self.hot_step[hot], 2 * horizon + np.arange(shortfalls)])  # σ_k, then z
        slack_vals = np.concatenate([-np.ones(hot_count), np.ones(shortfalls)])
        matrix = sp.csc_matrix(
            (np.concatenate([np.ones(count), gain.ravel(), slack_vals]),
             (np.concatenate([np.arange(count), dense_rows, count + np.arange(rows)]),
              np.concatenate([np.arange(count), dense_cols, slack_cols]))),
            shape=(count + rows, count))
        lower = np.concatenate([np.zeros(count), np.full(hot_count, -np.inf), self.target_bound])
        upper = np.concatenate([np.ones(horizon), np.full(count - horizon, np.inf), self.hot_bound[hot],
                                np.full(shortfalls, np.inf)])
        diagonal = np.concatenate([np.full(horizon, settings.regularisation), np.full(horizon, 2.0 * settings.overheat_quadratic),
                                   np.full(shortfalls, 2.0 * settings.shortfall_quadratic)])
        linear = np.concatenate([np.full(horizon, settings.energy), np.full(horizon, settings.overheat_linear),
                                 np.full(shortfalls, settings.shortfall_linear)])
        solver = osqp.OSQP()
        solver.setup(sp.diags(diagonal, format="csc"), linear, matrix, lower, upper, verbose=False,
                     eps_abs=settings.solver_tolerance, eps_rel=settings.solver_tolerance, polishing=True,
                     max_iter=settings.solver_max_iterations)
        start = np.zeros(count)
        start[:horizon] = warm
        over = self.hot_gain[hot] @ warm - self.hot_bound[hot]
        np.maximum.at(start, horizon + self.hot_step[hot], over)  # σ_k covering its rows' excess
        start[2 * horizon:] = np.maximum(self.target_bound - self.target_gain @ warm, 0.0)
        solver.warm_start(x=start)
        result = solver.solve(raise_error=False)
        time_s = float(result.info.setup_time + result.info.solve_time + result.info.polish_time)
        status = str(result.info.status)
        if result.x is None or not np.all(np.isfinite(result.x)):
            return None, status, time_s, matrix.shape[0]
        return result.x, status, time_s, matrix.shape[0]


def _sintering_samples(free_k, reach_k, goal_k):
    """``(sample, target)`` pairs: each target is asked to reach ``goal_k`` at the first
    substep end at which full power from now on could bring it there, or, if none can,
    at the one where full power brings it closest. A target already there unheated
    needs nothing and is left out. Asking for the earliest feasible end is what makes
    the receding horizon heat now: asked for later, every plan would put the heating
    off to its last steps, where less of it leaks away, and no plan's first step would
    ever heat."""
    if free_k.shape[1] == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    best = free_k + reach_k
    feasible = best >= goal_k
    first = np.where(feasible.any(axis=0), feasible.argmax(axis=0), best.argmax(axis=0))
    targets = np.arange(free_k.shape[1])
    needed = (free_k < goal_k).any(axis=0) & (reach_k[first, targets] > 1e-6)
    return first[needed], targets[needed]


class MPCAgent:
    """What both variants share: the horizon, the per-member programme, the interface.

    ``physics`` is the env's read-only physics view (``env.unwrapped.physics``); what
    each variant reads of it is in its docstring. ``settings`` an :class:`MPCSettings`
    (or keyword overrides of the variant's defaults).
    """

    learned = False
    privileged = None
    name = "MPC"
    default_settings = MPCSettings()

    def __init__(self, physics, settings=None, **overrides):
        base = self.default_settings if settings is None else settings
        if not isinstance(base, MPCSettings):
            raise ValueError(f"settings must be an MPCSettings record, got {type(base).__name__}")
        self.settings = base.replace(**overrides) if overrides else base
        self.physics = physics
        self.max_power_w = float(physics.max_power_w)
        self.control_dt_s = float(physics.control_dt)
        # the task's window, K: PA12's 180–300 °C (paper Table 1, §4), or 198–300 °C where
        # a target must melt through (LayerScan)
        self.sintering_k, self.degradation_k = (float(celsius_to_kelvin(value)) for value in physics.sintering_window_c)
        self.scene = physics.scene
        self.footprint = physics.footprint
        self.beam_radius_m = float(self.scene.laser.radius_m)
        self._qp = HorizonQP(self.settings)
        self._models = {}
        self.reset(_member_count(physics))

    @classmethod
    def from_env(cls, env, settings=None, **overrides):
        """The agent for ``env`` (single or vector, wrapped or not)."""
        physics = getattr(env.unwrapped, "physics", None)
        if physics is None:
            raise ValueError(f"env {env!r} has no physics view (env.unwrapped.physics); the MPC needs the v1 envs")
        return cls(physics, settings, **overrides)

    def reset(self, num_envs=1):
        """Forget every member's plan; ``num_envs`` must match the env's members."""
        members = _member_count(self.physics)
        if int(num_envs) != members:
            raise ValueError(f"num_envs must be the env's {members} member(s), got {num_envs!r}")
        self._previous = [None] * members
        self.plans = [None] * members  # the last act's PlanResult per member, for diagnostics

    def model(self, conductivity_scale=1.0):
        """The linear model at one conductivity scale (built once, 0.2–0.4 s: one
        symmetric eigendecomposition of the 1200-particle bed)."""
        key = float(conductivity_scale)
        if key not in self._models:
            self._models[key] = LinearThermalModel(self.scene, self.control_dt_s, conductivity_scale=key)
        return self._models[key]

    def _keep_models(self, scales):
        """Drop the models no member uses any more (each holds two dense N × N arrays)."""
        wanted = {float(scale) for scale in scales}
        for key in [key for key in self._models if key not in wanted]:
            del self._models[key]

    def _forget(self, member):
        """A fresh episode for ``member``: its last plan was another episode's."""
        self._previous[member] = None
        self.plans[member] = None

    def plan(self, member, model, temperature_k, step, laser_scale, unsintered, hot_offset_k=0.0,
             hot_laser_scale=None, absorption_field=None, modes=None, remainder_modes=None):
        """Solve member's horizon from step ``step``: ``temperature_k`` all particles
        (N,) K now, ``unsintered`` (N,) bool targets still to sinter, ``laser_scale`` the
        absorbed share's multiplier, ``absorption_field`` (N,) each particle's own (None:
        an even bed). ``hot_offset_k`` (K, a number or one per particle) and
        ``hot_laser_scale`` make the hot constraints pessimistic (an estimator's
        uncertainty). Returns the
        :class:`PlanResult`, or None once the episode's plan is over."""
        physics = self.physics
        centers_all = physics.beam_centers_m(member)
        left = len(centers_all) - step
        if left <= 0:
            return None
        horizon = min(self.settings.horizon_steps, left)
        centers = centers_all[step:step + horizon]
        lit = _laser_on(physics, member)[step:step + horizon]
        if not lit.any():
            result = PlanResult(np.zeros(horizon), "laser off on the whole horizon", 0.0, 0, 0, float(np.max(temperature_k)))
            self._previous[member], self.plans[member] = np.zeros(horizon), result
            return result
        rows = self._rows(centers[lit])
        response = model.horizon_response(temperature_k, centers, rows, laser_scale, lit, absorption_field,
                                          modes=modes, remainder_modes=remainder_modes)
        hot_response = None
        offset = hot_offset_k if np.ndim(hot_offset_k) == 0 else np.asarray(hot_offset_k)[rows]
        if np.any(offset) or (hot_laser_scale is not None and hot_laser_scale != laser_scale):
            ratio = (hot_laser_scale if hot_laser_scale is not None else laser_scale) / laser_scale
            hot_response = HorizonResponse(rows, response.free_k + offset, response.gain_k_w * ratio,
                                           response.substeps)
        previous = self.plans[member]
        result = self._qp.solve(
            response, self.max_power_w, np.ones(len(rows), dtype=bool), unsintered[rows],
            self.degradation_k - self.settings.hot_margin_k, self.sintering_k + self.settings.sinter_margin_k,
            previous_share=self._previous[member], hot_response=hot_response,
            first_substep=step * centers.shape[1],
            binding_hint=None if previous is None else previous.binding_keys,
        )
        self._previous[member] = result.power_w / self.max_power_w
        self.plans[member] = result
        return result

    def _rows(self, lit_centers_m):
        """Particles the horizon's lit beam can heat: centres within r_l + guard."""
        particle, _ = self.footprint.particles_within(lit_centers_m.reshape(-1, 2), self.beam_radius_m + self.settings.guard_m)
        return np.unique(particle)

    def _actions(self, powers_w):
        powers_w = np.clip(np.asarray(powers_w, dtype=float), 0.0, self.max_power_w)
        return power_to_action(powers_w, self.max_power_w).astype(np.float32)[:, None]


class PrivilegedMPCAgent(MPCAgent):
    """MPC (privileged: true parameters and state).

    Reads from the env's ``physics`` view, every step: all particles' true temperatures,
    the episode's true ``conductivity_scale`` (its own linear model per distinct value),
    ``power_gain × absorption_scale`` (the laser's true effective gain), the uneven
    bed's absorptance field (``physics.absorption_field``, ``(B, N)``, where the view has
    one; without it the bed is taken as even), which targets
    have sintered (tracked by the env at every integration substep), the step count, and
    the beam's planned positions and laser schedule. Ignores the observation. Sensor
    noise and delay do not reach it. Its model error is then only the model's own (at
    most 0.02 K a step against the exponential reference, see
    :mod:`sls_agents.linear_model`) plus the env's integrator's (the default "fast"
    preset is within 1 K of the reference), which the 4 K hot margin covers.
    """

    privileged = True
    name = "MPC (privileged: true parameters and state)"

    def act(self, observations=None):
        physics = self.physics
        params = physics.params
        temperatures_k = physics.temperature_c + ZERO_CELSIUS_K
        unsintered = physics.targets & ~physics.sintered
        field = _absorption_field(physics)
        steps = physics.step_count
        self._keep_models(params["conductivity_scale"])
        powers = np.zeros(len(steps))
        for member in range(len(steps)):
            if steps[member] == 0:
                self._forget(member)
            model = self.model(params["conductivity_scale"][member])
            scale = float(params["power_gain"][member] * params["absorption_scale"][member])
            result = self.plan(member, model, temperatures_k[member], int(steps[member]), scale, unsintered[member],
                               absorption_field=None if field is None else field[member])
            powers[member] = 0.0 if result is None else result.power_w[0]
        return self._actions(powers)


def _member_count(physics):
    for name in ("members", "simulator_members"):
        if hasattr(physics, name):
            return int(getattr(physics, name))
    return int(np.shape(physics.temperature_c)[0])


def _absorption_field(physics):
    """Each member's absorbed-share multipliers ``(B, N)``, or None for even beds (or a
    view that does not say)."""
    field = getattr(physics, "absorption_field", None)
    if field is None:
        return None
    field = np.asarray(field, dtype=float)
    return None if np.all(field == 1.0) else field


def _laser_on(physics, member):
    """The member's laser schedule ``(S, K)``; all on where the view has none."""
    if hasattr(physics, "laser_on"):
        return np.asarray(physics.laser_on(member), dtype=bool)
    return np.ones(np.shape(physics.beam_centers_m(member))[:2], dtype=bool)


SENSOR_NOISE_K = 1.0
"""The camera noise the observer assumes, K (one standard deviation per patch sample):
the middle of the 0–1.5 K the hardest test split draws (sls_env.tasks.randomization).
The observer never reads an episode's own draw."""

MODEL_ERROR_K = 3.0
"""The observer's prior on its own error at a patch sample, K: a bed whose absorptance
varies by tens of percent from place to place, an unknown conductivity (±35 % on the
hardest split) and the per-particle start noise. Against SENSOR_NOISE_K it sets how
much of an innovation is believed: 3² / (3² + 1²) = 90 %."""

PRIOR_GAIN_SIGMA = 0.3
"""Prior standard deviation of the laser's local effective gain (power gain × absorption
scale × the bed's local absorptance) about its nominal 1: the hardest test split's
0.64–1.5 global range, before any local unevenness."""

GAIN_MEMORY = 0.7
"""Share of the local gain's deviation from nominal kept per control step
(dimensionless): the beam moves about a beam radius a step, onto powder whose
absorptance is its own (the envs' uneven beds vary over 0.2–0.8 mm), so what was
learnt a few steps back fades to the prior, as does its confidence."""

UNCERTAINTY_SIGMAS = 2.0
"""The hot constraints use a gain this many standard deviations above its estimate,
for the steps ahead and for the heat of the steps the delayed camera has not yet shown."""

GAIN_RANGE = (0.5, 2.5)
"""Bounds on the estimated gain (dimensionless), against a filter fed nonsense; the
hot constraints never plan on less than nominal (see ObservedMPCAgent)."""

CORRECTION_REACH = 1.0
"""Width of the kernel that spreads a patch sample's correction to its neighbours, in
units of the patch's sample spacing (a sample speaks for the particles around it, and
for those between samples half each)."""

CORRECTION_PRIOR = 0.2
"""Weight of 'no correction' in that spreading (dimensionless, against a weight of 1 at
a sample's own particle): a particle far from every sample keeps its prediction."""


class _Observer:
    """One member's state estimate for one candidate sensor delay d (0 to 2 steps).

    A Luenberger observer on the nominal linear model: the estimate is propagated with
    the commanded powers at the current local gain estimate η̂; each observation, which
    shows the patch d steps ago, corrects the estimate of that time by
    MODEL_ERROR_K² / (MODEL_ERROR_K² + SENSOR_NOISE_K²) of the innovation at the patch's
    particles, spread to their neighbours by a Gaussian kernel (:func:`_spread`), and the
    correction is carried to the present exactly through the model's modes (the states
    of the last d steps are kept for it). η̂ is a scalar Kalman filter on the
    innovation's projection on the heat the last step's laser put into the patch; it
    fades towards its prior by GAIN_MEMORY a step, so it follows the beam over an uneven
    bed.
    """

    def __init__(self, model, start_k, delay):
        self.model = model
        self.delay = delay
        start = model.to_modes(start_k)
        # the modal state at each of the last delay + 1 steps, newest last, with the unit-gain
        # heat the step before each put in
        self.states = [start]
        self.heats = [np.zeros(model.count)]
        self.gain = 1.0
        self.gain_variance = PRIOR_GAIN_SIGMA**2
        self.score = 0.0  # Σ of squared normalised innovations: the likelihood's test of d

    def advance(self, power_w, deposit_modes, remainder_modes, substeps):
        """Carry the estimate over one control step at the commanded ``power_w`` W, given
        the step's unit-W deposits in modes ``(N, K)`` (laser schedule applied) and the
        radiative remainder ``(N,)``."""
        decay, phi = self.model.substep_factors(substeps)
        state, heat = self.states[-1].copy(), np.zeros(self.model.count)
        for substep in range(substeps):
            state = decay * state + phi * (remainder_modes + self.gain * power_w * deposit_modes[:, substep])
            heat = decay * heat + phi * power_w * deposit_modes[:, substep]
        self.states.append(state)
        self.heats.append(heat)
        del self.states[:-(self.delay + 1)], self.heats[:-(self.delay + 1)]
        # the new step's powder is only partly the last one's: back towards the prior
        self.gain = 1.0 + GAIN_MEMORY * (self.gain - 1.0)
        self.gain_variance = GAIN_MEMORY**2 * self.gain_variance + (1.0 - GAIN_MEMORY**2) * PRIOR_GAIN_SIGMA**2

    def see(self, patch_rows, observed_k, valid, positions_m, spacing_m):
        """Read an observation of the patch ``delay`` steps ago: ``patch_rows`` the
        particles it showed, ``observed_k`` ``(49,)`` their temperatures as seen (K),
        ``valid`` the samples inside the camera's range. Updates the gain and the score
        and returns the state correction of that time, ``(N,)`` K, for :meth:`apply`."""
        age = min(self.delay, len(self.states) - 1)
        index = len(self.states) - 1 - age
        rows = patch_rows[valid]
        if not len(rows):
            return np.zeros(self.model.count)
        out_of = self.model.out_of_modes(rows)
        predicted = out_of @ self.states[index]
        innovation = observed_k[valid] - predicted
        noise = SENSOR_NOISE_K**2 + MODEL_ERROR_K**2
        self.score += float(innovation @ innovation) / noise
        heat = out_of @ self.heats[index]
        energy = float(heat @ heat)
        if energy > 1e-6:
            # η̂ from the innovation's share along the laser's own footprint in the patch.
            # The samples' errors are one field, not independent draws (an uneven bed, a
            # conductivity off nominal), so the patch counts as one measurement: its noise
            # is the samples' count times one sample's
            pooled = noise * len(rows)
            gain_k = self.gain_variance * energy + pooled
            self.gain = float(np.clip(self.gain + self.gain_variance * float(heat @ innovation) / gain_k, *GAIN_RANGE))
            self.gain_variance *= pooled / gain_k
        share = MODEL_ERROR_K**2 / noise
        local, values = _spread(positions_m, rows, share * innovation, spacing_m)
        correction = np.zeros(self.model.count)
        correction[local] = values
        return correction

    def apply(self, correction_modes, step_decay):
        """Add a correction, in modal form, to the state of the time the last observation
        showed, and carry it to the present: each later state gains it decayed by
        e^{λΔt} per step, as the linear model would have carried it."""
        index = len(self.states) - 1 - min(self.delay, len(self.states) - 1)
        for later in range(index, len(self.states)):
            self.states[later] = self.states[later] + correction_modes * step_decay ** (later - index)

    def unseen_heat_modes(self, step_decay):
        """The laser heat (at unit gain, modal form) of the steps since the image the
        latest observation showed: what a wrong gain has put into the bed unseen."""
        unseen = np.zeros(self.model.count)
        for age, heat in enumerate(reversed(self.heats[len(self.heats) - self.delay:] if self.delay else [])):
            unseen = unseen + heat * step_decay**age
        return unseen


def _spread(positions_m, rows, values, spacing_m):
    """A correction known at the particles ``rows`` spread to every particle within three
    kernel widths of them: ``(particles, values)``, by Gaussian weights with a weight
    CORRECTION_PRIOR on zero (so it fades away from the samples)."""
    width = CORRECTION_REACH * spacing_m
    known = positions_m[rows, :2]
    lower, upper = known.min(axis=0) - 3.0 * width, known.max(axis=0) + 3.0 * width
    xy = positions_m[:, :2]
    local = np.flatnonzero(np.all((xy >= lower) & (xy <= upper), axis=1))
    distance2 = ((xy[local, None, :] - known[None, :, :]) ** 2).sum(axis=2)
    weight = np.exp(-0.5 * distance2 / width**2)
    return local, (weight @ values) / (CORRECTION_PRIOR + weight.sum(axis=1))


class ObservedMPCAgent(MPCAgent):
    """MPC (observation only: nominal model, estimated state and local laser gain).

    What it reads: the observation's 7 × 7 patch (θ of the particle nearest each sample,
    noisy and late by the episode's unknown sensor delay) and its unsintered share;
    and, from the env's ``physics`` view, only the task's geometry and the clock, which
    a machine's controller knows from its job: the scene as built (nominal bed,
    material and preheat), the beam's planned positions and laser schedule, the target
    particles, which particle each patch sample shows at each step, and the step count.
    Never the temperatures, the episode's parameters, the bed's absorptance or which
    particles sintered.

    What it assumes: the nominal model (conductivity_scale 1, an even bed, nominal
    absorbed fraction) with a local laser gain it estimates, and the nominal sensor
    (noise SENSOR_NOISE_K, delay unknown in 0–2 steps). It runs one :class:`_Observer`
    per candidate delay and plans on the one whose innovations are the smallest; the
    bed is taken to start uniform at the nominal preheat, and the first observations
    correct it. The plan holds the hot constraints with the gain UNCERTAINTY_SIGMAS
    standard deviations (at least PRIOR_GAIN_SIGMA each: the powder ahead of the beam
    is unseen) above its estimate or above nominal, whichever is higher, and adds what
    that gain would have put into the bed in the steps the late camera has not shown
    yet; it counts a target as sintered once its
    estimate reaches T_low plus the sinter margin (or once the observation says none
    is left), and keeps wider margins than the privileged variant for what the
    observer cannot see (the heat under the beam since the delayed image, the bed's
    absorptance ahead of the beam).
    """

    privileged = False
    name = "MPC (observation only: nominal model, estimated state and laser gain)"
    default_settings = MPCSettings(hot_margin_k=10.0, sinter_margin_k=3.0)

    def reset(self, num_envs=1):
        super().reset(num_envs)
        self._observers = [None] * len(self._previous)
        self._commands_w = np.zeros(len(self._previous))
        self._sintered = [None] * len(self._previous)
        self._remainders = [None] * len(self._previous)  # ρ of each member's estimate, modal form
        self._positions_m = np.asarray(self.physics.positions_m, dtype=float)
        # the patch spans ±1.5 beam radii in 7 samples (sls_env.tasks.observation)
        self._spacing_m = 3.0 * self.beam_radius_m / 6.0

    def act(self, observations):
        physics = self.physics
        observations = np.atleast_2d(np.asarray(observations, dtype=float))
        steps = physics.step_count
        targets = physics.targets
        model = self.model(1.0)
        step_decay = model.substep_factors(1)[0]
        powers = np.zeros(len(steps))
        # every pass over the N × N eigenvectors is a read of 11 MB: the observers' work
        # is batched so that a step makes three (corrections, estimate, remainder)
        for member in range(len(steps)):
            step = int(steps[member])
            observers = self._observers[member]
            if step == 0 or observers is None:
                self._forget(member)
                start = np.broadcast_to(np.asarray(self.scene.initial_temperature_k, dtype=float), (model.count,))
                observers = self._observers[member] = [_Observer(model, start, delay)
                                                       for delay in range(MAX_SENSOR_DELAY_STEPS + 1)]
                self._sintered[member] = np.zeros(model.count, dtype=bool)
                self._remainders[member] = model.source_modes(model.remainder_w(start))
            else:
                previous = step - 1
                centers = physics.beam_centers_m(member)[previous]
                lit = _laser_on(physics, member)[previous]
                deposit = model.deposit_modes(centers) * lit[None, :]
                for observer in observers:
                    observer.advance(self._commands_w[member], deposit, self._remainders[member], len(centers))
            theta = observations[member, :PATCH_SAMPLES]
            valid = (theta > THETA_LOW) & (theta < THETA_HIGH)
            seen_k = THETA_CENTER_C + THETA_SCALE_K * theta + ZERO_CELSIUS_K
            corrections = np.stack([
                observer.see(physics.patch_particles(member, max(step - observer.delay, 0)), seen_k, valid,
                             self._positions_m, self._spacing_m)
                for observer in observers], axis=1)
            for observer, correction in zip(observers, model.to_modes(corrections).T):
                observer.apply(correction, step_decay)
            best = min(observers, key=lambda observer: observer.score)
            modes = best.states[-1]
            temperature_k, unseen_k = model.from_modes(np.stack([modes, best.unseen_heat_modes(step_decay)], axis=1)).T
            remainder = self._remainders[member] = model.source_modes(model.remainder_w(temperature_k))
            sintered = self._sintered[member]
            watched = np.flatnonzero(targets[member] & ~sintered)
            if observations[member, UNSINTERED_SHARE] <= 0.0:
                sintered[watched] = True  # the camera says every target has sintered
            elif len(watched):
                sintered[watched[temperature_k[watched] >= self.sintering_k + self.settings.sinter_margin_k]] = True
            # the hot constraints plan on a pessimistic gain, never below nominal, and add
            # what the steps the camera has not shown yet would have heated at it
            spread = max(float(np.sqrt(best.gain_variance)), PRIOR_GAIN_SIGMA)
            hot_gain = max(best.gain, 1.0) + UNCERTAINTY_SIGMAS * spread
            result = self.plan(member, model, temperature_k, step, best.gain, targets[member] & ~sintered,
                               hot_offset_k=np.maximum((hot_gain - best.gain) * unseen_k, 0.0),
                               hot_laser_scale=hot_gain, modes=modes, remainder_modes=remainder)
            powers[member] = 0.0 if result is None else result.power_w[0]
        self._commands_w = powers.copy()
        return self._actions(powers)
