"""Model-predictive control of the laser power on the engine's own linear thermal model.

Every control step, for every batch member, a quadratic programme over the next H
control steps is solved with OSQP and its first power is applied (receding horizon):

    minimise    Σ_t (w_z z_t² + v_z z_t)  +  Σ_k (w_σ σ_k² + v_σ σ_k)  +  ε Σ_k p_k  +  ½ r Σ_k p_k²
    over        p_k ∈ [0, 1]  (commanded power / max_power_w, one per step k < H),
                σ_k ≥ 0, z_t ≥ 0
    subject to  T̂_m,i(p) − σ_k(m) ≤ 300 °C − hot margin       every substep end m, particle i near the beam path
                T̂_m_t,t(p) + z_t ≥ 180 °C + sinter margin      target t not yet sintered

with T̂ = free + gain·p the prediction of :class:`~sls_agents.linear_model.LinearThermalModel`
(affine in the powers; see :mod:`sls_agents.linear_model`). The hot slacks σ make the
limit soft, so the programme is always feasible, at a price (v_σ per K) no shortfall
can outbid. m_t is the first substep end at which full power from now on could
sinter target t (or, if none can, the one where it comes closest): asked for later,
every plan would put the heating off to its last steps, where less of it leaks away,
and the receding horizon, which applies only first steps, would never heat. A target
once sintered (180 °C reached) drops out: the window's lower edge is met once, so heat
spent on it afterwards is waste.

The agents act through the repository's agent interface (``reset(num_envs)``,
``act(observations) -> (B, 1)`` actions, :meth:`MPCAgent.from_env`):
:class:`PrivilegedMPCAgent` reads the true temperatures, the episode's true parameters
and which targets have sintered from the env's read-only ``physics`` view: the best
this model-based controller can do, a reference for the others, not a deployable
controller.
"""

from dataclasses import dataclass, fields

import numpy as np
import osqp
import scipy.sparse as sp

from sls_env.dem.units import ZERO_CELSIUS_K, celsius_to_kelvin
from sls_env.dem.validation import require_non_negative, require_positive
from sls_env.tasks.reward import SINTERING_WINDOW_C

from .linear_model import HorizonResponse, LinearThermalModel

SINTERING_K, DEGRADATION_K = (float(celsius_to_kelvin(value)) for value in SINTERING_WINDOW_C)
"""PA12's sintering window, K: 180 °C sinters, above 300 °C degrades (paper Table 1, §4)."""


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
    ``hot_margin_k`` below 300 °C is the predicted peak allowed; ``sinter_margin_k``
    above 180 °C the temperature a target is asked to reach. ``guard_m`` widens the
    beam's reach for the constrained particles: heat a particle takes from a lit
    neighbour. Weights: ``shortfall``
    w_z per K² and v_z per K of a target's shortfall; ``overheat`` w_σ per K² and v_σ per
    K above the limit; ``energy`` ε per control step at full power; ``regularisation`` r
    keeps the programme strictly convex, so that its solution is unique.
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
        problem = _Programme(
            settings, horizon,
            hot_gain[hot_m, hot_r], hot_limit_k - hot_free[hot_m, hot_r], step_of[hot_m],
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
        result = solver.solve()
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
             hot_laser_scale=None):
        """Solve member's horizon from step ``step``: ``temperature_k`` all particles
        (N,) K now, ``unsintered`` (N,) bool targets still to sinter, ``laser_scale`` the
        absorbed share's multiplier. ``hot_offset_k`` and ``hot_laser_scale`` make the hot
        constraints pessimistic (an estimator's uncertainty). Returns the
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
        response = model.horizon_response(temperature_k, centers, rows, laser_scale, lit)
        hot_response = None
        if hot_offset_k or (hot_laser_scale is not None and hot_laser_scale != laser_scale):
            ratio = (hot_laser_scale if hot_laser_scale is not None else laser_scale) / laser_scale
            hot_response = HorizonResponse(rows, response.free_k + hot_offset_k, response.gain_k_w * ratio,
                                           response.substeps)
        previous = self.plans[member]
        result = self._qp.solve(
            response, self.max_power_w, np.ones(len(rows), dtype=bool), unsintered[rows],
            DEGRADATION_K - self.settings.hot_margin_k, SINTERING_K + self.settings.sinter_margin_k,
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
        shares = np.clip(np.asarray(powers_w, dtype=float) / self.max_power_w, 0.0, 1.0)
        return (2.0 * shares - 1.0).astype(np.float32)[:, None]


class PrivilegedMPCAgent(MPCAgent):
    """MPC (privileged: true parameters and state).

    Reads from the env's ``physics`` view, every step: all particles' true temperatures,
    the episode's true ``conductivity_scale`` (its own linear model per distinct value),
    ``power_gain × absorption_scale`` (the laser's true effective gain), which targets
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
        steps = physics.step_count
        self._keep_models(params["conductivity_scale"])
        powers = np.zeros(len(steps))
        for member in range(len(steps)):
            if steps[member] == 0:
                self._forget(member)
            model = self.model(params["conductivity_scale"][member])
            scale = float(params["power_gain"][member] * params["absorption_scale"][member])
            result = self.plan(member, model, temperatures_k[member], int(steps[member]), scale, unsintered[member])
            powers[member] = 0.0 if result is None else result.power_w[0]
        return self._actions(powers)


def _member_count(physics):
    for name in ("members", "simulator_members"):
        if hasattr(physics, name):
            return int(getattr(physics, name))
    return int(np.shape(physics.temperature_c)[0])


def _laser_on(physics, member):
    """The member's laser schedule ``(S, K)``; all on where the view has none."""
    if hasattr(physics, "laser_on"):
        return np.asarray(physics.laser_on(member), dtype=bool)
    return np.ones(np.shape(physics.beam_centers_m(member))[:2], dtype=bool)
