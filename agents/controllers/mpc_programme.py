"""The horizon's quadratic programme of the model-predictive controller
(:mod:`sls_agents.controllers.mpc`, whose docstring states it), assembled per batch
member and solved with OSQP, its many nearly parallel hot rows generated as needed."""

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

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
    """Assembles and solves the programme of :mod:`sls_agents.controllers.mpc` for one horizon."""

    def __init__(self, settings):
        self.settings = settings

    def solve(self, response, max_power_w, hot_rows, target_rows, hot_limit_k, sinter_goal_k, previous_share=None,
              hot_response=None, first_substep=0, binding_hint=None):
        """Powers for one member. ``response`` a :class:`~sls_agents.controllers.linear_model.HorizonResponse`;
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
        diagonal = np.concatenate([np.full(horizon, settings.regularisation),
                                   np.full(horizon, 2.0 * settings.overheat_quadratic),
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
