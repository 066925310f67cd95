"""Temperature integrators behind one interface.

An integrator advances ``(N, B)`` temperatures of a :class:`~sls_env.dem.heat.HeatModel`
over a duration with a laser source that is constant over it, and books every joule in
an :class:`~sls_env.dem.energy.EnergyLedger`. New schemes register in ``INTEGRATORS``.

The schemes, from cheapest to most exact:

- ``explicit_euler``: the paper's forward Euler, one step per call; refuses an unstable step.
- ``substepped_euler``: forward Euler cut into stable (and, if asked, shorter) substeps.
- ``rkl2``: Runge–Kutta–Legendre super-time-stepping, second order, explicit; s stages
  are stable up to (s² + s − 2)/4 forward-Euler steps.
- ``backward_euler`` and ``crank_nicolson``: the θ-method (θ = 1, ½) with a sparse LU
  factorisation computed once per conductance graph and step size.
- ``exponential``: the matrix exponential of the augmented affine system
  (``scipy.sparse.linalg.expm_multiply``), exact for a piecewise-constant source; the
  reference the accuracy study measures everything against.

Radiation, the one nonlinear term, enters the implicit and exponential schemes
Newton-linearised around the step's starting temperature, T⁴ ≈ 4Tₙ³T − 3Tₙ⁴, so it never
limits their stability. Each scheme books, per effect, exactly the heat its own update
adds to Σ C_i T_i, so the ledger closes to round-off for every one of them.

Given a ``tolerance_k`` (the fidelity presets pass their documented bound), ``rkl2`` and
``exponential`` control their own error: each batch member cuts a step into pieces where
the step's predicted temperature change (the rate at its start times its length) or
radiation's curvature over it would cost more than the tolerance, scaled by
max(1, ΔT / 100 K) with ΔT the member's rise above its coldest boundary temperature
(the criteria are in :mod:`sls_env.dem.kernels`). A step that needs no cut is computed as
without control.
"""

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import kernels

STABILITY_SAFETY = 0.9
"""Share of the monotone forward-Euler bound that substeps use (dimensionless): margin for
round-off and for a radiative stiffness that grows within a substep."""


def forward_euler_step(model, temperature_k, step_s, laser_w, ledger, laser_total_w):
    """T ← T + Δt·C⁻¹·q(T); the ledger books Δt times each boundary flow at the same T,
    which is exactly what the update adds to Σ C_i T_i."""
    rate = model.temperature_rate_k_s(temperature_k, laser_w)
    for effect, heat_w in model.boundary_heat_w(temperature_k).items():
        ledger.add(effect, step_s * heat_w)
    if laser_total_w is not None:
        ledger.add("laser", step_s * laser_total_w)
    rate *= step_s
    rate += temperature_k
    return rate


class ExplicitEuler:
    """The paper's scheme (section 3.5): one forward-Euler step per call, of the whole
    duration. A duration above the stability bound is refused, never run unstable."""

    name = "explicit_euler"

    def advance(self, model, temperature_k, duration_s, laser_w, ledger):
        limit = model.stability_limit_s(temperature_k)
        if duration_s > limit * (1.0 + 1e-12):
            raise ValueError(
                f"explicit_euler step {duration_s:.3e} s exceeds this bed's stability bound "
                f"{limit:.3e} s (Gershgorin, min C_i / Σ G_ij); use a shorter step or the "
                f"'substepped_euler' integrator"
            )
        if model.compiled:
            return _compiled_euler(model, temperature_k, float(duration_s), np.inf, 0.0, laser_w, ledger)[0]
        return forward_euler_step(model, temperature_k, duration_s, laser_w, ledger, _laser_total(laser_w))


_NO_LASER = (np.empty((2, 0), dtype=np.int64), np.empty(0))


def _laser_arrays(laser_w, members):
    """A laser source as the kernels' three arrays (none: empty, zero power)."""
    if laser_w is None:
        return (*_NO_LASER, np.zeros(members))
    return laser_w.rows, laser_w.share, laser_w.power_w


def _laser_total(laser_w):
    """The absorbed power per member the numpy paths book, None without a laser."""
    return None if laser_w is None else laser_w.total_w


def _ledger_rows(model, ledger, laser_w):
    """The ledger's flow book, with the rows this model and source add to opened."""
    return ledger.open_flow_rows(model.booked_rows_with_laser if laser_w is not None else model.booked_rows)


class _KernelArguments:
    """The arguments a kernel call shares with the previous one, kept while the model's
    packing (one per model and conductivity scale), the laser source and the ledger are
    the same objects (references are held, so that an object cannot be replaced by
    another at the same address): the model's operator, its member conduction and the
    laser arrays, spread for :func:`kernels.rkl2_advance_spread`, and the ledger's flow
    book."""

    def __init__(self):
        self._for = None
        self.arguments = None
        self.flows = None

    def update(self, model, laser_w, ledger, members):
        known = self._for
        operator = model.kernel_operator()
        if known is None or not (operator is known[0] and laser_w is known[1] and ledger is known[2]
                                 and members == known[3]):
            _require_scaled_members(model.member_conduction, members)
            self._for = (operator, laser_w, ledger, members)
            self.arguments = (*operator, model.member_conduction, *_laser_arrays(laser_w, members))
            self.flows = _ledger_rows(model, ledger, laser_w)
        return self


def _require_scaled_members(member_conduction, members):
    """Per-member conductivity scales fit only a batch of that size (the kernels index
    them by member, unchecked)."""
    if member_conduction is not None and member_conduction.shape[1] != members:
        raise ValueError(
            f"temperatures have {members} batch members but the conductivity scale was set for "
            f"{member_conduction.shape[1]}; set conductivity_scale with one value per member"
        )


def _threaded(rows):
    """The kernels' ``threaded`` for a bed of ``rows`` particles: True where it is large
    enough to share among threads, else None, which keeps the threaded pass out of the
    compiled code (:func:`kernels._heat_pass`)."""
    return True if rows >= kernels.THREADED_MIN_ROWS else None


def _compiled_euler(model, temperature_k, duration_s, max_step_s, safety, laser_w, ledger):
    """Forward Euler through :func:`kernels.euler_advance`: ``(temperatures, substeps)``."""
    if not temperature_k.flags.c_contiguous:
        temperature_k = np.ascontiguousarray(temperature_k, dtype=float)
    out = np.empty_like(temperature_k)
    scratch = np.empty_like(temperature_k)
    flows = _ledger_rows(model, ledger, laser_w)
    members = temperature_k.shape[1]
    _require_scaled_members(model.member_conduction, members)
    taken = kernels.euler_advance_spread(*model.kernel_operator(), model.member_conduction,
                                         *_laser_arrays(laser_w, members), temperature_k, duration_s, max_step_s,
                                         safety, out, scratch, flows, _threaded(temperature_k.shape[0]))
    return out, taken


class SubsteppedEuler:
    """Forward Euler split into equal substeps no longer than ``safety`` × the stability
    bound, re-evaluated each substep (the radiative part of the bound depends on T), nor
    longer than ``max_step_s`` when an accuracy target asks for shorter ones."""

    name = "substepped_euler"

    def __init__(self, safety=STABILITY_SAFETY, max_step_s=np.inf):
        if not (0.0 < safety <= 1.0):
            raise ValueError(f"substepped_euler safety must be a share of the stability bound in (0, 1], "
                             f"got {safety!r}")
        self.safety = float(safety)
        self.max_step_s = _require_step("substepped_euler", max_step_s)
        self.substeps_taken = 0

    def advance(self, model, temperature_k, duration_s, laser_w, ledger):
        if model.compiled:
            temperature_k, taken = _compiled_euler(model, temperature_k, float(duration_s), float(self.max_step_s),
                                                   float(self.safety), laser_w, ledger)
            self.substeps_taken += taken
            return temperature_k
        laser_total_w = _laser_total(laser_w)
        remaining = duration_s
        while remaining > 0.0:
            limit = min(self.safety * model.stability_limit_s(temperature_k), self.max_step_s)
            pieces = max(1, math.ceil(remaining / limit - 1e-12)) if 0.0 < limit < math.inf else 1
            step = remaining / pieces
            temperature_k = forward_euler_step(model, temperature_k, step, laser_w, ledger, laser_total_w)
            self.substeps_taken += 1
            remaining = 0.0 if pieces == 1 else remaining - step
        return temperature_k


def equal_steps(duration_s, max_step_s):
    """``(count, step)``: the fewest equal steps, none longer than ``max_step_s``. The
    tolerance keeps a duration that is an exact multiple of the step (up to round-off)
    from gaining a spurious extra step."""
    if not math.isfinite(max_step_s):
        return 1, duration_s
    count = max(1, math.ceil(duration_s / max_step_s - 1e-9))
    return count, duration_s / count


def _require_step(name, max_step_s):
    if not (max_step_s > 0.0):
        raise ValueError(f"{name} max_step_s must be a positive number of seconds (or inf), got {max_step_s!r}")
    return float(max_step_s)


# ---------------------------------------------------------------------- RKL2
def rkl2_stages(step_over_forward_euler_limit):
    """Fewest RKL2 stages s ≥ 2 stable for a step of the given multiple of the forward-Euler
    limit: s(s + 1) − 2 ≥ 4·ratio (Meyer, Balsara & Aslam, J. Comput. Phys. 257 (2014) 594,
    eq. 20); the kernels' own count, so that both backends take the same stages."""
    return int(kernels.rkl2_stage_count(float(step_over_forward_euler_limit), 0))


def rkl2_coefficients(stages):
    """(μ̃₁, [(μ_j, ν_j, μ̃_j, γ̃_j) for j = 2..s]) of the RKL2 recursion (Meyer, Balsara &
    Aslam 2014, eqs. 16–19): b_j = (j² + j − 2)/(2j(j + 1)) with b₀ = b₁ = b₂ = 1/3,
    a_j = 1 − b_j, w₁ = 4/(s² + s − 2)."""
    s = int(stages)
    b = [1.0 / 3.0] * 3 + [(j * j + j - 2.0) / (2.0 * j * (j + 1.0)) for j in range(3, s + 1)]
    w1 = 4.0 / (s * s + s - 2.0)
    rows = []
    for j in range(2, s + 1):
        mu = (2.0 * j - 1.0) / j * b[j] / b[j - 1]
        nu = -(j - 1.0) / j * b[j] / b[j - 2]
        mu_tilde = mu * w1
        gamma_tilde = -(1.0 - b[j - 1]) * mu_tilde
        rows.append((mu, nu, mu_tilde, gamma_tilde))
    return b[1] * w1, rows


def _combine(books, weights):
    """Σ weight·book over dicts of per-effect heat (J per member), zero weights skipped;
    a weight is a number or one per member."""
    total = {}
    for book, weight in zip(books, weights):
        if np.all(np.asarray(weight) == 0.0):
            continue
        for effect, heat in book.items():
            total[effect] = total.get(effect, 0.0) + weight * heat
    return total


class RKL2:
    """Second-order Runge–Kutta–Legendre super-time-stepping (Meyer, Balsara & Aslam 2014).

    Steps of at most ``max_step_s``, each of the fewest stages its stability needs (at
    least ``stages`` when given): s stages cost s right-hand sides and are stable up to
    (s² + s − 2)/4 times ``safety`` × the forward-Euler bound, so the cost grows with the
    square root of the step instead of linearly. Every stage is an affine combination of
    earlier ones, so the ledger follows the same recursion and stays exact.

    The stages are counted at the bound of the step's predicted end, not its start:
    heating raises radiation's stiffness 4ζσA·T³ within a step, and a count from the start
    would leave the step unstable. Each batch member cuts a step into pieces of its own
    when its state asks for it (:func:`~sls_env.dem.kernels.rkl2_piece_passes`): always
    when the stiffness would more than double over it, and, with ``tolerance_k`` given,
    when the step's predicted linear error or radiation's curvature over it would exceed
    ``tolerance_k`` × max(1, ΔT / 100 K), ΔT how far the member's hottest particle is
    above the coldest temperature the bed exchanges heat with (for the envs, the
    preheat). Members never share a cut: each one's trajectory is its own whatever its
    batch. ``steps_taken`` counts the steps the batch took (a cut step counts its pieces).
    """

    name = "rkl2"

    def __init__(self, max_step_s=np.inf, safety=STABILITY_SAFETY, stages=None, tolerance_k=None):
        self.max_step_s = _require_step("rkl2", max_step_s)
        self.safety = safety
        self.stages = stages
        self.tolerance_k = _require_tolerance("rkl2", tolerance_k)
        self.stages_taken = 0
        self.steps_taken = 0
        self._shared = _KernelArguments()
        self._work = None  # the kernel's stage buffers, kept between calls

    def advance(self, model, temperature_k, duration_s, laser_w, ledger):
        count, step = equal_steps(duration_s, self.max_step_s)
        if model.compiled:
            return self._compiled_advance(model, temperature_k, count, step, laser_w, ledger)
        return self._numpy_advance(model, temperature_k, count, step, laser_w, ledger)

    def _compiled_advance(self, model, temperature_k, count, step_s, laser_w, ledger):
        if not temperature_k.flags.c_contiguous:
            temperature_k = np.ascontiguousarray(temperature_k, dtype=float)
        out = np.empty_like(temperature_k)
        shared = self._shared.update(model, laser_w, ledger, temperature_k.shape[1])
        work = self._work
        if work is None or work.shape[1:] != temperature_k.shape:
            work = self._work = np.empty((5, *temperature_k.shape))
        passes, rounds = kernels.rkl2_advance_spread(
            *shared.arguments, temperature_k, count, float(step_s), self.safety, self.stages or 0, self.tolerance_k,
            out, work, shared.flows, _threaded(temperature_k.shape[0]),
        )
        self.stages_taken += passes
        self.steps_taken += rounds
        return out

    def fused_arguments(self, model, laser_w, ledger, shape, duration_s):
        """What :func:`kernels.rkl2_advance_spread` takes for an advance of ``duration_s``
        of ``shape`` ``(N, B)`` temperatures of ``model`` under ``laser_w``, for a caller
        that fuses that advance into a compiled call of its own and counts what it
        returns with :meth:`count_taken`: ``(count, step_s, safety, minimum_stages,
        tolerance_k, work, flows, threaded)``, then the operator's fields, the member
        conduction and the laser's arrays. None where the advance is not the compiled
        one (a numpy model)."""
        if not model.compiled:
            return None
        shared = self._shared.update(model, laser_w, ledger, shape[1])
        return (*self._fused_numbers(shape, duration_s), shared.flows, _threaded(shape[0]), *shared.arguments)

    def _fused_numbers(self, shape, duration_s):
        """``(count, step_s, safety, minimum_stages, tolerance_k, work)`` of an advance of
        ``duration_s`` of ``shape`` temperatures made in a caller's compiled call."""
        count, step_s = equal_steps(duration_s, self.max_step_s)
        work = self._work
        if work is None or work.shape[1:] != shape:
            work = self._work = np.empty((5, *shape))
        return count, float(step_s), self.safety, self.stages or 0, self.tolerance_k, work

    def substep_arguments(self, model, ledger, shape, duration_s):
        """:meth:`fused_arguments` for a caller that gathers a laser deposit of its own
        for each advance (a moving beam's): ``(count, step_s, safety, minimum_stages,
        tolerance_k, work, flows, threaded)``, then the operator's fields and the member
        conduction, the flows' laser row opened. None where the advance is not the
        compiled one."""
        if not model.compiled:
            return None
        _require_scaled_members(model.member_conduction, shape[1])
        return (*self._fused_numbers(shape, duration_s), ledger.open_flow_rows(model.booked_rows_with_laser),
                _threaded(shape[0]), *model.kernel_operator(), model.member_conduction)

    def count_taken(self, passes, rounds):
        """Counts the stage passes and rounds of advances made through
        :meth:`fused_arguments` or :meth:`substep_arguments`."""
        self.stages_taken += passes
        self.steps_taken += rounds

    def _numpy_advance(self, model, temperature_k, count, step_s, laser_w, ledger):
        """The kernel's rounds (:func:`~sls_env.dem.kernels.rkl2_advance`) in numpy: the
        same tests on the same numbers, so that both backends cut the same steps."""
        laser_total_w = _laser_total(laser_w)
        members = temperature_k.shape[1]
        inverse_capacity = 1.0 / model.heat_capacity_j_k[:, None]
        rate_max = model.radiative_rate_max
        coldest = kernels.coldest_boundary_k(model.kernel_operator().scalars)
        steps_left = np.full(members, count)
        left = np.full(members, float(step_s))
        minimum = self.stages or 0
        while True:
            rate0 = model.heat_rate_w(temperature_k, laser_w) * inverse_capacity
            flows0 = model.boundary_heat_w(temperature_k)
            if laser_total_w is not None:
                flows0["laser"] = laser_total_w
            size = np.abs(rate0).max(axis=0)
            rise = np.maximum(rate0.max(axis=0), 0.0)
            hottest = model.member_hottest_k(temperature_k)
            if hottest is None:
                hottest = temperature_k.max(axis=0)
            spread = hottest - coldest if coldest == coldest else np.zeros(members)
            active = steps_left > 0
            piece = np.where(active, left, 0.0)
            ends = model.member_limits_at_s(hottest + piece * rise, members)
            cut = []
            for b in np.flatnonzero(active):
                end_stiffness = 1.0 / ends[b]
                floor = end_stiffness - 4.0 * rate_max * ((hottest[b] + piece[b] * rise[b]) ** 3 - hottest[b] ** 3)
                if not kernels.rkl2_piece_passes(piece[b], size[b], hottest[b], spread[b], end_stiffness, floor,
                                                 rate_max, self.safety, self.tolerance_k):
                    if math.isfinite(size[b]) and math.isfinite(hottest[b]) and math.isfinite(end_stiffness):
                        cut.append(b)
            if cut:
                starts = model.member_limits_at_s(hottest, members)
                for b in cut:
                    piece[b] = kernels.rkl2_piece_s(left[b], size[b], rise[b], hottest[b], spread[b], 1.0 / starts[b],
                                                    rate_max, self.safety, self.tolerance_k)
                ends = model.member_limits_at_s(hottest + piece * rise, members)
            limits = self.safety * ends
            stages = [0] * members
            for b in np.flatnonzero(active):
                usable = 0.0 < limits[b] < math.inf
                stages[b] = max(rkl2_stages(piece[b] / limits[b]) if usable else 2, minimum)
            temperature_k = self._step(model, temperature_k, piece, stages, laser_w, ledger, laser_total_w, rate0,
                                       flows0)
            self.stages_taken += max(stages)
            self.steps_taken += 1
            finished = active & (piece == left)
            steps_left[finished] -= 1
            left = np.where(finished, step_s, np.where(active, left - piece, left))
            if not np.any(steps_left > 0):
                return temperature_k

    @staticmethod
    def _member_coefficients(stages):
        """(μ̃₁, [(μ, ν, μ̃, γ̃) per stage]) with one entry per member in each: a member
        whose stages are done is carried through with (1, 0, 0, 0), and one with no
        stages (it has finished its steps) from the first stage on, with μ̃₁ = 0."""
        tables = [rkl2_coefficients(count) if count else (0.0, []) for count in stages]
        mu1 = np.array([first for first, _ in tables])
        carried = (1.0, 0.0, 0.0, 0.0)
        rows = []
        for stage in range(max(stages) - 1):
            entries = [table[stage] if stage < len(table) else carried for _, table in tables]
            rows.append(tuple(np.array(column) for column in zip(*entries)))
        return mu1, rows

    @classmethod
    def _step(cls, model, temperature_k, step_s, stages, laser_w, ledger, laser_total_w, rate0, flows0):
        """One RKL2 step of each member's own length ``step_s`` ``(B,)`` and stages, from
        the rate and flows at the start."""
        inverse_capacity = 1.0 / model.heat_capacity_j_k[:, None]

        def rate_and_flows(state):
            rate = model.heat_rate_w(state, laser_w) * inverse_capacity
            flows = model.boundary_heat_w(state)
            if laser_total_w is not None:
                flows["laser"] = laser_total_w
            return rate, flows

        mu1, rows = cls._member_coefficients(stages)
        base = temperature_k
        # Y_j and the heat booked so far B_j obey the same affine recursion, so that
        # Σ C Y_j − Σ C Y_0 = Σ B_j at every stage
        previous, previous_book = base, {}
        current = base + mu1 * step_s * rate0
        current_book = _combine([flows0], [mu1 * step_s])
        for mu, nu, mu_tilde, gamma_tilde in rows:
            rate, flows = rate_and_flows(current)
            following = (
                mu * current + nu * previous + (1.0 - mu - nu) * base
                + mu_tilde * step_s * rate + gamma_tilde * step_s * rate0
            )
            following_book = _combine(
                [current_book, previous_book, flows, flows0],
                [mu, nu, mu_tilde * step_s, gamma_tilde * step_s],
            )
            previous, previous_book = current, current_book
            current, current_book = following, following_book
        for effect, heat_j in current_book.items():
            ledger.add(effect, heat_j)
        return current


def _require_tolerance(name, tolerance_k):
    """None (no error control) as infinity; otherwise a positive number of kelvin."""
    if tolerance_k is None:
        return math.inf
    if not (tolerance_k > 0.0):
        raise ValueError(f"{name} tolerance_k must be a positive number of kelvin (or None for no error control), "
                         f"got {tolerance_k!r}")
    return float(tolerance_k)


# ---------------------------------------------------------------------- θ-method
REFACTOR_CONTRACTION = 0.05
"""Refactorise when the radiative Jacobian has drifted so far from the factorised one that
the correction sweep contracts by less than this per sweep (dimensionless): below it a
few sweeps reach RADIATION_TOLERANCE_K; above it a new factorisation is cheaper."""

RADIATION_TOLERANCE_K = 1e-6
"""The correction sweeps stop once a sweep changes the step's temperature increment by
less than this, K. The error left is the contraction (≤ REFACTOR_CONTRACTION, ≈ 5e-4 in
the paper scene at 1 ms) times that change: ≤ 5e-8 K, far below anything the accuracy
study resolves; and the ledger books the slope actually applied, so it stays exact."""

MAX_CORRECTION_SWEEPS = 12
"""Bound on correction sweeps per step; never reached below REFACTOR_CONTRACTION, where
12 sweeps shrink the first correction by 0.05¹² ≈ 2e-16."""

FACTORISATIONS_KEPT = 4
"""Factorisations kept per integrator and conductivity scale in use (one per step size
in use; an env uses one)."""


class _Factorisation:
    """LU of F = C/h − θ(M − D_ref) for one heat model, conductivity scale and step h,
    where D_ref is the radiative Jacobian at the temperatures it was computed for and θ
    is ``implicit_weight``."""

    def __init__(self, model, step_s, implicit_weight, temperature_k, conductivity_scale=1.0):
        self.model = model
        self.step_s = step_s
        self.conductivity_scale = conductivity_scale
        reference = np.mean(temperature_k, axis=1, keepdims=True)
        self.radiation_jacobian_w_k = model.radiation_jacobian_w_k(reference)[:, 0]
        matrix = (sp.diags(model.heat_capacity_j_k / step_s + implicit_weight * self.radiation_jacobian_w_k)
                  - implicit_weight * model.linear_operator_w_k(conductivity_scale))
        # F is symmetric: a symmetric fill-reducing ordering halves SuperLU's fill here
        self.lu = spla.splu(sp.csc_matrix(matrix), permc_spec="MMD_AT_PLUS_A")


class ThetaMethod:
    """C (T_{n+1} − T_n)/h = (1 − θ)·q(T_n) + θ·q̂(T_{n+1}), θ the ``implicit_weight`` and
    q̂ the heat rate with T⁴ Newton-linearised around T_n; θ = 1 is backward Euler (first
    order, L-stable), θ = ½ Crank–Nicolson (second order, A-stable). Unknown: the
    increment ΔT,

        (C/h − θ J_n) ΔT = q(T_n),   J_n = M − diag(4ζσA Tₙ³).

    The matrix is factorised once per conductance graph and step size. The radiative
    part of J_n changes with T, a change δ = diag(4ζσA(Tₙ³ − T_ref³)) that correction
    sweeps ΔT ← F⁻¹(q − θ δ ΔT) take up (each contracts by at most θ·h·max|δ|/C, tiny
    for this model); a drift that would contract slower than REFACTOR_CONTRACTION
    refactorises at the current temperatures instead.

    The ledger books the walls and convection at T_n + θΔT (they are affine, so this is
    the time average the update uses) and radiation at the linearisation the last sweep
    applied, so that Σ C ΔT equals the booked heat to the solver's round-off.

    Members at different conductivity scales have different M: each distinct scale has
    its own factorisation and solves for its own members.
    """

    name = "theta_method"
    implicit_weight = None
    """θ of the θ-method: the weight of the step's end in its heat rate (dimensionless)."""

    def __init__(self, max_step_s=np.inf):
        self.max_step_s = _require_step(self.name, max_step_s)
        self._factors = []
        self.factorisations = 0

    def advance(self, model, temperature_k, duration_s, laser_w, ledger):
        count, step = equal_steps(duration_s, self.max_step_s)
        for _ in range(count):
            temperature_k = self._step(model, temperature_k, step, laser_w, ledger)
        return temperature_k

    def _factorisation(self, model, step_s, temperature_k, conductivity_scale=1.0, scales_in_use=(1.0,)):
        implicit_weight = self.implicit_weight
        for factor in self._factors:
            if (factor.model is model and factor.conductivity_scale == conductivity_scale
                    and abs(factor.step_s - step_s) <= 1e-12 * step_s):
                if model.radiates:
                    drift = model.radiation_jacobian_w_k(temperature_k) - factor.radiation_jacobian_w_k[:, None]
                    # ‖F⁻¹‖∞ ≤ max h/C_i (F's rows exceed their off-diagonal sums by C_i/h),
                    # so a sweep shrinks its error by at least this factor
                    contraction = implicit_weight * step_s * np.max(np.abs(drift)) / np.min(model.heat_capacity_j_k)
                    if contraction > REFACTOR_CONTRACTION:
                        self._factors.remove(factor)
                        break
                return factor
        # a new graph (a moving bed re-assembles its model) makes older factors useless,
        # and so does a conductivity scale no member uses any more
        kept = FACTORISATIONS_KEPT * len(scales_in_use) - 1
        self._factors = [factor for factor in self._factors
                         if factor.model is model and factor.conductivity_scale in scales_in_use][-kept:]
        factor = _Factorisation(model, step_s, implicit_weight, temperature_k, conductivity_scale)
        self._factors.append(factor)
        self.factorisations += 1
        return factor

    def _step(self, model, temperature_k, step_s, laser_w, ledger):
        laser_total_w = _laser_total(laser_w)
        implicit_weight = self.implicit_weight
        groups = model.conductivity_groups()
        rate_w = model.heat_rate_w(temperature_k, laser_w)
        if len(groups) == 1:
            increment, linearised_w = self._increment(model, temperature_k, step_s, rate_w, groups[0][0],
                                                      (groups[0][0],))
        else:
            scales = tuple(scale for scale, _ in groups)
            increment = np.empty_like(temperature_k)
            linearised_w = np.empty_like(temperature_k) if model.radiates else None
            for scale, members in groups:
                part, linearised = self._increment(model, temperature_k[:, members], step_s, rate_w[:, members],
                                                   scale, scales)
                increment[:, members] = part
                if linearised is not None:
                    linearised_w[:, members] = linearised
        if model.radiates:
            ledger.add("radiation",
                       step_s * (model.radiation_heat_w(temperature_k) - implicit_weight * linearised_w.sum(axis=0)))
        for effect, heat_w in model.linear_boundary_heat_w(temperature_k + implicit_weight * increment).items():
            ledger.add(effect, step_s * heat_w)
        if laser_total_w is not None:
            ledger.add("laser", step_s * laser_total_w)
        return temperature_k + increment

    def _increment(self, model, temperature_k, step_s, rate_w, conductivity_scale, scales_in_use):
        """ΔT of members that share one conductivity scale, and the radiative slope the
        last sweep applied (W, None without radiation)."""
        implicit_weight = self.implicit_weight
        factor = self._factorisation(model, step_s, temperature_k, conductivity_scale, scales_in_use)
        increment = self._solve(factor, rate_w)
        if not model.radiates:
            return increment, None
        drift = model.radiation_jacobian_w_k(temperature_k) - factor.radiation_jacobian_w_k[:, None]
        for _ in range(MAX_CORRECTION_SWEEPS):
            lagged = drift * increment
            corrected = self._solve(factor, rate_w - implicit_weight * lagged)
            change = np.max(np.abs(corrected - increment))
            increment = corrected
            if change <= RADIATION_TOLERANCE_K:
                break
        # the last solve applied the radiative slope D_ref·ΔT + δ·ΔT_previous (lagged, W)
        return increment, factor.radiation_jacobian_w_k[:, None] * increment + lagged

    @staticmethod
    def _solve(factor, rhs_w):
        return factor.lu.solve(np.ascontiguousarray(rhs_w))


class BackwardEuler(ThetaMethod):
    """The θ-method at θ = 1: first order, L-stable (stiff modes are damped, never
    oscillate), monotone for a linear bed at any step."""

    name = "backward_euler"
    implicit_weight = 1.0


class CrankNicolson(ThetaMethod):
    """The θ-method at θ = ½: second order, A-stable; modes with λh > 2 decay with
    alternating sign, so it suits steps up to about the bed's conduction time scale."""

    name = "crank_nicolson"
    implicit_weight = 0.5


# ---------------------------------------------------------------------- exponential
EXPONENTIAL_MAX_STEP_S = 1e-4
"""Default longest step of the exponential scheme, s. Without radiation any step is
exact; with it, the Newton linearisation is renewed at least this often, which keeps the
paper scene within 1e-3 K of a half-as-long step (measured by ``sls-study accuracy``)."""


class _AugmentedPattern:
    """The sparsity of A = [[J, g, 0], [0, 0, 0], [I, 0, 0]] for one heat model, built once:
    each step only writes J's diagonal (its radiative part changes with T) and the source
    column g into a copy of the stored values, instead of assembling a block matrix."""

    def __init__(self, model, conductivity_scale=1.0):
        self.model = model
        self.conductivity_scale = conductivity_scale
        count = model.heat_capacity_j_k.shape[0]
        linear = sp.coo_matrix(model.linear_operator_w_k(conductivity_scale))
        inverse_capacity = 1.0 / model.heat_capacity_j_k
        diagonal = np.arange(count)
        # J = C⁻¹M with every diagonal entry stored (zero where M has none), then the source
        # column at index `count` in every one of the first `count` rows
        rows = np.concatenate([linear.row, diagonal, diagonal])
        cols = np.concatenate([linear.col, diagonal, np.full(count, count)])
        values = np.concatenate([linear.data * inverse_capacity[linear.row], np.zeros(count), np.zeros(count)])
        order = np.lexsort((cols, rows))
        rows, cols, values = rows[order], cols[order], values[order]
        # merge M's own diagonal with the stored zeros (duplicates are adjacent after sorting)
        first = np.ones(len(rows), dtype=bool)
        first[1:] = (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])
        group = np.cumsum(first) - 1
        merged = np.zeros(int(first.sum()))
        np.add.at(merged, group, values)
        rows, cols = rows[first], cols[first]
        # the integral rows: d(∫Δ)/dt = Δ
        rows = np.concatenate([rows, count + 1 + diagonal])
        cols = np.concatenate([cols, diagonal])
        self.values = np.concatenate([merged, np.ones(count)])
        size = 2 * count + 1
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=size))])
        self.indices = cols
        self.diagonal_at = np.flatnonzero((rows == cols) & (rows < count))
        self.source_at = np.flatnonzero(cols == count)
        self.base_trace = float(merged[(rows[: len(merged)] == cols[: len(merged)])].sum())
        self.inverse_capacity = inverse_capacity
        self.size = size

    def matrix(self, radiation_slope_w_k, source_k_s):
        """A for one member, with J = C⁻¹(M − diag(slope)) and the column g; and its trace."""
        values = self.values.copy()
        slope = radiation_slope_w_k * self.inverse_capacity
        values[self.diagonal_at] -= slope
        values[self.source_at] = source_k_s
        matrix = sp.csr_matrix((values, self.indices, self.indptr), shape=(self.size, self.size))
        return matrix, self.base_trace - float(slope.sum())


class Exponential:
    """T(t_n + h) from the exact exponential of the system linearised at T_n.

    With J = C⁻¹(M − diag(4ζσA Tₙ³)) and g = C⁻¹q(T_n), the increment obeys
    dΔ/dt = JΔ + g exactly when radiation is absent; the augmented state
    z = (Δ, κ, ∫Δ dt) obeys dz/dt = A z with A = [[J, g/κ, 0], [0, 0, 0], [I, 0, 0]], and
    ``expm_multiply`` evaluates z(h) = e^{hA} z(0) to double precision. The integral row
    gives the time-averaged temperature that every flow is booked at, so the ledger is
    exact for what is integrated. κ scales the source column to J's norm, which keeps
    ``expm_multiply`` from taking needless substeps. With radiation it is the
    exponential Rosenbrock–Euler scheme (second order in h); batch members are solved
    one at a time, since their linearisations differ, each with the M of its own
    conductivity scale (one pattern per distinct scale in use).

    The linearisation of T⁴ is its only error. With ``tolerance_k`` given, each member
    cuts a step into halves, quarters, … until that error, bounded particle by particle
    (:func:`linearised_piece_s`), is within ``tolerance_k`` per 100 K of the step's
    predicted change; a step that needs no cut is computed exactly as without control.
    ``steps_taken`` counts the steps of the batch (a cut step counts its pieces).
    """

    name = "exponential"

    def __init__(self, max_step_s=EXPONENTIAL_MAX_STEP_S, tolerance_k=None):
        self.max_step_s = _require_step(self.name, max_step_s)
        self.tolerance_k = _require_tolerance(self.name, tolerance_k)
        self.steps_taken = 0
        self._patterns = {}  # conductivity scale → its _AugmentedPattern, for the current model

    def _patterns_for(self, model):
        """The patterns of the scales in use, built where missing; the rest dropped."""
        known = self._patterns
        patterns = {}
        for scale, _ in model.conductivity_groups():
            pattern = known.get(scale)
            patterns[scale] = (pattern if pattern is not None and pattern.model is model
                               else _AugmentedPattern(model, scale))
        self._patterns = patterns
        return patterns

    def advance(self, model, temperature_k, duration_s, laser_w, ledger):
        self._patterns_for(model)
        count, step = equal_steps(duration_s, self.max_step_s if model.radiates else np.inf)
        if not model.radiates or self.tolerance_k == math.inf:
            for _ in range(count):
                temperature_k = self._step(model, temperature_k, step, laser_w, ledger)
                self.steps_taken += 1
            return temperature_k
        members = temperature_k.shape[1]
        inverse_capacity = 1.0 / model.heat_capacity_j_k
        where, coefficient = model.radiative_rates()
        steps_left = np.full(members, count)
        left = np.full(members, float(step))
        while np.any(steps_left > 0):
            source = model.heat_rate_w(temperature_k, laser_w) * inverse_capacity[:, None]
            size = np.abs(source).max(axis=0)
            active = steps_left > 0
            piece = np.where(active, left, 0.0)
            for b in np.flatnonzero(active):
                piece[b] = linearised_piece_s(left[b], np.abs(source[where, b]), temperature_k[where, b], coefficient,
                                              size[b], self.tolerance_k)
            # no member cut and none finished: the step every member takes without control
            whole = step if np.all(piece == step) else piece
            temperature_k = self._step(model, temperature_k, whole, laser_w, ledger, source)
            self.steps_taken += 1
            finished = active & (piece == left)
            steps_left[finished] -= 1
            left = np.where(finished, step, np.where(active, left - piece, left))
        return temperature_k

    def _step(self, model, temperature_k, step_s, laser_w, ledger, source=None):
        """One step of ``step_s`` (a number, or one per member, 0 for a member that stays
        put), from the heat rate C⁻¹q at the start if given."""
        laser_total_w = _laser_total(laser_w)
        count, members = temperature_k.shape
        inverse_capacity = 1.0 / model.heat_capacity_j_k
        if source is None:
            source = model.heat_rate_w(temperature_k, laser_w) * inverse_capacity[:, None]
        radiation_slope = model.radiation_jacobian_w_k(temperature_k)
        steps = np.broadcast_to(step_s, (members,))
        increment = np.zeros_like(temperature_k)
        integral = np.zeros_like(temperature_k)
        every_member = np.arange(members)
        for conductivity_scale, group in model.conductivity_groups():
            pattern = self._patterns[conductivity_scale]
            # ‖J‖₁ ≤ 2·max|J_ii| (M is diagonally dominant): the scale for the source column
            jacobian_norm = 2.0 * np.max(np.abs(pattern.values[pattern.diagonal_at])
                                         + radiation_slope[:, group].max(axis=1) * pattern.inverse_capacity) + 1e-300
            for member in every_member[group]:
                member_step = steps[member]
                if member_step == 0.0:
                    continue
                column = source[:, member]
                scale = max(1.0, np.abs(column).sum() / jacobian_norm)
                matrix, trace = pattern.matrix(radiation_slope[:, member], column / scale)
                start = np.zeros(pattern.size)
                start[count] = scale
                end = spla.expm_multiply(member_step * matrix, start, traceA=member_step * trace)
                increment[:, member] = end[:count]
                integral[:, member] = end[count + 1:]
        if np.ndim(step_s) == 0:
            mean = temperature_k + integral / step_s
        else:
            mean = temperature_k + integral / np.where(steps > 0.0, steps, 1.0)
        for effect, heat_w in model.linear_boundary_heat_w(mean).items():
            ledger.add(effect, step_s * heat_w)
        if model.radiates:
            ledger.add("radiation",
                       step_s * model.radiation_heat_w(temperature_k) - (radiation_slope * integral).sum(axis=0))
        if laser_total_w is not None:
            ledger.add("laser", step_s * laser_total_w)
        return temperature_k + increment


def linearised_piece_s(step_s, rate_k_s, temperature_k, coefficient, rate_abs_k_s, tolerance_k):
    """The longest of step, step/2, step/4, … over which the tangent to T⁴ at the start
    errs by at most ``tolerance_k`` per 100 K (``kernels.SPREAD_SCALE_K``) of the piece's
    largest predicted change h·rate_abs: the step control of a scheme whose only error is
    that linearisation (the exponential one). For a radiating particle at T whose
    temperature rate is R and whose T⁴ coefficient ζσA/C is k, the error over a piece of
    h, with δ(s) = s·R growing along it, is h·k·d²(2T² + T·d + d²/5), d = h·R (the
    integral of (T + δ)⁴ − T⁴ − 4T³δ ≤ 6T²δ² + 4Tδ³ + δ⁴). It has one sign (T⁴ lies above
    its tangent, so a step under-counts the radiated heat) and adds up over the steps of
    a transient; held to a share of each step's change, it adds up to at most that share
    of the transient's whole change, the relative tolerance the presets promise. A
    non-finite state takes the whole step."""
    if not (np.all(np.isfinite(rate_k_s)) and np.all(np.isfinite(temperature_k))) or not rate_k_s.size:
        return step_s
    per_kelvin = tolerance_k / kernels.SPREAD_SCALE_K
    piece = step_s
    for _ in range(kernels.MAX_HALVINGS):
        change = piece * rate_k_s
        error = piece * coefficient * change * change * (2.0 * temperature_k * temperature_k + temperature_k * change
                                                         + 0.2 * change * change)
        if error.max() <= per_kelvin * piece * rate_abs_k_s:
            return piece
        piece *= 0.5
    return piece


INTEGRATORS = {
    cls.name: cls for cls in (ExplicitEuler, SubsteppedEuler, RKL2, BackwardEuler, CrankNicolson, Exponential)
}


def make_integrator(name_or_instance, **options):
    """An integrator by name (``options`` go to its constructor, e.g. ``max_step_s``), or
    the instance itself."""
    if not isinstance(name_or_instance, str):
        return name_or_instance
    if name_or_instance not in INTEGRATORS:
        known = ", ".join(sorted(INTEGRATORS))
        raise ValueError(f"integrator must be one of {known}; got {name_or_instance!r}")
    return INTEGRATORS[name_or_instance](**options)


NON_FINITE_TEMPERATURE = "temperature became non-finite; this is a bug, please report the scene"


def finite_or_raise(temperature_k, compiled=False):
    """A non-finite temperature is a bug in the physics, never a value to pass on."""
    finite = kernels.all_finite(temperature_k) if compiled else np.all(np.isfinite(temperature_k))
    if not finite:
        raise FloatingPointError(NON_FINITE_TEMPERATURE)
    return temperature_k
