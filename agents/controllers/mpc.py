"""Model-predictive control of the laser power on the engine's own linear thermal model.

Every control step, for every batch member, a quadratic programme over the next H
control steps is solved with OSQP and its first power is applied (receding horizon):

    minimise    Σ_t (w_z z_t² + v_z z_t)  +  Σ_k (w_σ σ_k² + v_σ σ_k)  +  ε Σ_k p_k  +  ½ r Σ_k p_k²
    over        p_k ∈ [0, 1]  (commanded power / max_power_w, one per step k < H),
                σ_k ≥ 0, z_t ≥ 0
    subject to  T̂_m,i(p) − σ_k(m) ≤ T_high − hot margin       every substep end m, particle i near the beam path
                T̂_m_t,t(p) + z_t ≥ T_low + sinter margin      target t not yet sintered

with (T_low, T_high) the task's window (PA12's 180–300 °C; 198–300 °C on LayerScan, whose
targets must melt through) and T̂ = free + gain·p the prediction of
:class:`~sls_agents.controllers.linear_model.LinearThermalModel`
(affine in the powers; see :mod:`sls_agents.controllers.linear_model`). The hot slacks σ make the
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
    observation_names,
)

from .linear_model import HorizonResponse, LinearThermalModel
from .mpc_observer import PRIOR_GAIN_SIGMA, UNCERTAINTY_SIGMAS, Observer
from .mpc_programme import HorizonQP, PlanResult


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
            raise ValueError(f"horizon_steps must be a positive integer number of control steps, "
                             f"got {self.horizon_steps!r}")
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
            known = [field.name for field in fields(self)]
            raise ValueError(f"unknown MPC setting(s) {sorted(unknown)}; known: {known}")
        return type(self)(**{**{field.name: getattr(self, field.name) for field in fields(self)}, **changes})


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
            raise ValueError(f"env {env!r} has no physics view (env.unwrapped.physics), which the MPC plans on: give "
                             "it one sls_env env or native vector env (member blocks have one view a block)")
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
            result = PlanResult(np.zeros(horizon), "laser off on the whole horizon", 0.0, 0, 0,
                                float(np.max(temperature_k)))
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
        particle, _ = self.footprint.particles_within(lit_centers_m.reshape(-1, 2),
                                                      self.beam_radius_m + self.settings.guard_m)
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
    :mod:`sls_agents.controllers.linear_model`) plus the env's integrator's (the default "fast"
    preset is within 1 K of the reference), which the 4 K hot margin covers.
    """

    privileged = True
    name = "MPC (privileged: true parameters and state)"
    sees_absorption_field = True

    def act(self, observations=None):
        physics = self.physics
        params = physics.params
        temperatures_k = physics.temperature_c + ZERO_CELSIUS_K
        unsintered = physics.targets & ~physics.sintered
        field = _absorption_field(physics) if self.sees_absorption_field else None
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


class FieldHiddenMPCAgent(PrivilegedMPCAgent):
    """The privileged MPC with the bed's absorptance field hidden: it plans on the true
    temperatures and parameters, the mean absorptance included, but takes the bed as
    even. The benchmark's second reference: the privileged MPC's lead over it is what
    knowing the field is worth, information no observation of the beam's neighbourhood
    carries before the beam heats it; what remains between it and an observation-only
    agent is estimation and control."""

    name = "MPC (privileged, absorptance field hidden)"
    sees_absorption_field = False


def _member_count(physics):
    if hasattr(physics, "members"):
        return int(physics.members)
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

    @classmethod
    def from_env(cls, env, settings=None, **overrides):
        """The agent for ``env``, whose observation must be the patch camera's: its
        observer reads the 7 × 7 patch and the unsintered share, which the versions
        observed by a machine's sensors do not give."""
        names = observation_names(env.unwrapped.task)
        if "unsintered_share" not in names:
            raise ValueError(f"the observation-only MPC reads the patch camera's observation (its 7 × 7 patch and "
                             f"unsintered share); {env.unwrapped.spec.id if env.unwrapped.spec else env!r} is observed "
                             "by a machine's sensors, which it does not model")
        return super().from_env(env, settings, **overrides)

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
                observers = self._observers[member] = [Observer(model, start, delay)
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
