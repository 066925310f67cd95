"""Every batch member's beam schedule, looked up once when its episode starts.

A task's :class:`~sls_env.tasks.protocol.EpisodePlan` says where the beam is at every
control step and beam substep and whether it may fire there (``lit_share``: for how much
of the substep, which a step multiplies the substep's power by). Stepping needs, at each
substep, the particles the beam heats and their absorbed shares; each observation, the
particles under the lit beam, the camera's particles (the patch's or the image's) and,
where the task observes the coaxial signal, the footprint's particles and weights at the
observation's position; the reward, the episode's targets. All of these follow from the
plan alone, so they are looked up here when an episode starts, one grid query each for
the whole episode, and kept read-only: a step only indexes them. The beam's heat is
handed to the bed's :class:`~sls_env.dem.beam_share.BeamShare`, which builds each
substep's deposit. A beam that never moves (``task.beam_moves`` false) stands at one
place in every episode, and its lookups are made once, at construction. A moving beam's
lookups are a function of its plan's beam positions alone (the member's uneven bed,
power gain and absorption scale act on them later, in the beam share), so the lookups of
the last few plans are kept: a task whose path is fixed plans the same positions every
episode, and its resets look nothing up.

Member tables are padded to the longest episode of the batch: a member indexed past its
own end reads its last entry (an empty deposit, for a moving beam's heat).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from ..dem.beam_share import BeamLookup, BeamShare
from ..tasks.observation import observation_layout

if TYPE_CHECKING:
    from ..dem.laser import BeamFootprint, LaserDeposit
    from ..dem.particles import Particles
    from ..tasks.protocol import EpisodePlan, Task


LOOKUP_CACHE_SIZE = 4
"""Plans whose lookups a schedule keeps (a few MB each on a process-scale bed)."""


def _read_only(array):
    array = np.ascontiguousarray(array)
    array.flags.writeable = False
    return array


def _offsets(groups, count):
    """``(count + 1,)`` row offsets of rows grouped by ``groups`` (non-decreasing, as the
    footprint's queries return them, beam by beam)."""
    return np.searchsorted(groups, np.arange(count + 1))


class MemberLookups(NamedTuple):
    """One member's lookups for its whole episode (read-only arrays). ``beam`` the beam's
    heat (:class:`~sls_env.dem.beam_share.BeamLookup`: the footprint's absorbed shares,
    before the member's field); ``active`` the particles under the lit beam by
    observation (rows ``active_offsets[s]`` to ``active_offsets[s + 1]``; None for a still
    beam, whose active particles are all of ``active``); ``patch`` the camera's particles,
    ``(S + 1, P)`` (``(P,)`` for a still beam); ``targets`` sorted and unique;
    ``coax_particle`` and ``coax_weight`` the footprint's particles and absorbed shares
    at each observation, rows ``coax_offsets[s]`` to ``coax_offsets[s + 1]`` (one
    observation for a still beam; no rows where the coaxial signal is not observed)."""

    beam: BeamLookup
    active: np.ndarray
    active_offsets: np.ndarray | None
    patch: np.ndarray
    targets: np.ndarray
    coax_particle: np.ndarray
    coax_weight: np.ndarray
    coax_offsets: np.ndarray


@njit(cache=True, nogil=True)
def mark_rows(mask, offsets, column, particle):
    """``mask[particle[r], b] = True`` for the rows ``offsets[b, column[b]]`` to
    ``offsets[b, column[b] + 1]`` of every member b."""
    for b in range(offsets.shape[0]):
        for r in range(offsets[b, column[b]], offsets[b, column[b] + 1]):
            mask[particle[r], b] = True


def _plan_key(plan):
    """What a moving beam's lookups depend on, exactly: the positions of its substeps and
    observations and where the laser may fire."""
    return (plan.centers_m.shape, plan.centers_m.tobytes(), plan.laser_on.tobytes(), plan.observed_centers_m.shape,
            plan.observed_centers_m.tobytes())


def _frozen(lookups):
    return lookups._replace(beam=BeamLookup(*(None if value is None else _read_only(value) for value in lookups.beam)),
                            **{name: None if getattr(lookups, name) is None else _read_only(getattr(lookups, name))
                               for name in ("active", "active_offsets", "patch", "targets", "coax_particle",
                                            "coax_weight", "coax_offsets")})


class BeamSchedule:
    """The plans of a batch's members and every lookup they need (see the module
    docstring). ``footprint`` is the bed's :class:`~sls_env.dem.laser.BeamFootprint`,
    ``patch_offsets_m`` the camera's ``(P, 2)`` sample offsets from the beam centre, m;
    ``beam_share`` the bed's :class:`~sls_env.dem.beam_share.BeamShare` the beam's heat
    is handed to; ``coax`` whether the observation holds the coaxial signal."""

    def __init__(self, footprint: BeamFootprint, beam_share: BeamShare, beam_radius_m: float, beam_moves: bool,
                 patch_offsets_m: np.ndarray, batch_size: int, substeps: int, features: int,
                 targetable: np.ndarray | None = None, coax: bool = False) -> None:
        self.footprint = footprint
        self._targetable = None if targetable is None else np.asarray(targetable, dtype=bool)
        self.beam_radius_m = float(beam_radius_m)
        self.beam_moves = bool(beam_moves)
        self.size = batch_size
        self.substeps = substeps
        self.beam_share = beam_share
        self._patch_offsets_m = patch_offsets_m
        self.coax = bool(coax)
        self._members = np.arange(batch_size)
        self._plans = [None] * batch_size
        self._lookups = [None] * batch_size
        self._still = None  # a still beam's centre and its frozen lookups by where the laser fires
        self._joined_still = None  # the still lookups the active and patch tables were joined from
        self._planned = OrderedDict()  # a moving beam's frozen lookups by plan (_plan_key)
        self._allocate(1, features)

    @classmethod
    def for_task(cls, task: Task, footprint: BeamFootprint, batch_size: int, substeps: int, particles: Particles,
                 beam_share: BeamShare | None = None) -> BeamSchedule:
        """An empty schedule for ``batch_size`` members of ``task`` on the bed of ``footprint``
        (``particles``: the bed's, of which the task says which may be targets), whose
        beam heat goes to ``beam_share`` (the simulator's; None: a share of the schedule's
        own, an even bed at unit scale, whose deposits carry the power they are given)."""
        share = BeamShare(batch_size, particles.count) if beam_share is None else beam_share
        layout = observation_layout(task)
        return cls(footprint, share, task.beam_radius_m, task.beam_moves, layout.sample_offsets_m, batch_size,
                   substeps, len(task.path_features), task.targetable(particles), layout.observes_coax)

    # ------------------------------------------------------------------ set-up
    def _allocate(self, steps, features):
        """Room for every member's plan of up to ``steps`` steps."""
        size, substeps = self.size, self.substeps
        self.centers_m = np.zeros((size, steps, substeps, 2))
        self.laser_on = np.zeros((size, steps, substeps), dtype=bool)
        self.lit_share = np.zeros((size, steps, substeps))
        self.observed_centers_m = np.zeros((size, steps + 1, 2))
        self.features = np.zeros((size, steps + 1, features), dtype=np.float32)
        self.patch_particles = np.zeros((size, steps + 1, len(self._patch_offsets_m)), dtype=np.int64)
        for member, plan in enumerate(self._plans):
            if plan is not None:
                self._store(member)

    def start(self, plans: Mapping[int, EpisodePlan], fields: Mapping[int, np.ndarray | None]) -> None:
        """New episodes for some members: ``plans`` and ``fields`` map each to its
        :class:`~sls_env.tasks.protocol.EpisodePlan` and its uneven bed, ``(N,)``
        multipliers of its absorbed shares (None: an even bed), which the beam share
        takes (:meth:`~sls_env.dem.beam_share.BeamShare.set_field`) before the members'
        beam heat is handed to it."""
        for member, plan in plans.items():
            self._plans[member] = plan
            self.beam_share.set_field(member, fields[member])
            # both come frozen, the same objects for the same plan (a still beam's: at the
            # same centre, the laser firing as before)
            self._lookups[member] = self._still_lookups(plan) if not self.beam_moves else self._path_lookups(plan)
        if max(plan.steps for plan in plans.values()) > self.centers_m.shape[1]:
            self._allocate(max(plan.steps for plan in plans.values()), self.features.shape[2])
        else:
            for member in plans:
                self._store(member)
        self._join()

    def _still_lookups(self, plan):
        center = plan.centers_m[0, 0]
        if self._still is None or not np.array_equal(self._still[0], center):
            particle, _, share, remainder = self.footprint.deposit_shares(center[None, :])
            within = self.footprint.particles_within(center[None, :], self.beam_radius_m)[0]
            patch = self.footprint.nearest_particles(center + self._patch_offsets_m)
            seen = len(particle) if self.coax else 0  # the spot the coaxial detector looks at
            lookups = _frozen(MemberLookups(
                beam=BeamLookup(particle, share, np.array([0, len(particle)]), remainder), active=within,
                active_offsets=None, patch=patch, targets=self._allowed(np.unique(within)),
                coax_particle=particle[:seen], coax_weight=share[:seen], coax_offsets=np.array([0, seen])))
            # by whether the laser fires at the start and at all: the active particles and the targets
            variants = {(True, True): lookups}
            for first, any_on in ((True, False), (False, True), (False, False)):
                variants[first, any_on] = lookups._replace(active=lookups.active if first else lookups.active[:0],
                                                           targets=lookups.targets if any_on else lookups.targets[:0])
            self._still = (center.copy(), variants)
        return self._still[1][bool(plan.laser_on[0, 0]), bool(plan.laser_on.any())]

    def _path_lookups(self, plan):
        key = _plan_key(plan)
        lookups = self._planned.get(key)
        if lookups is not None:
            self._planned.move_to_end(key)
            return lookups
        lookups = self._planned[key] = _frozen(self._look_up_path(plan))
        while len(self._planned) > LOOKUP_CACHE_SIZE:
            self._planned.popitem(last=False)
        return lookups

    def _look_up_path(self, plan):
        steps, substeps = plan.laser_on.shape
        # a substep the laser does not fire in deposits nothing, and its column holds no
        # rows (most of a machine's hatch: the jumps, the sky writing, the cool-down)
        lit_columns = np.flatnonzero(plan.laser_on.ravel())
        particle, beam, share, lit_remainder = self.footprint.deposit_shares(
            plan.centers_m.reshape(-1, 2)[lit_columns] if len(lit_columns) else np.empty((0, 2)))
        beam = lit_columns[beam]
        remainder = None
        if lit_remainder is not None:
            remainder = np.zeros((2, steps * substeps))
            remainder[:, lit_columns] = lit_remainder
        observed = plan.observed_centers_m
        # the laser may fire at an observation's position during the step just taken
        # (its last substep) or, at the start, the first
        lit = np.concatenate([plan.laser_on[:1, 0], plan.laser_on[:, -1]])
        within, at = self.footprint.particles_within(observed, self.beam_radius_m)
        keep = lit[at]
        patch = self.footprint.nearest_particles(
            (observed[:, None, :] + self._patch_offsets_m[None, :, :]).reshape(-1, 2)).reshape(len(observed), -1)
        lit_centers = plan.centers_m[plan.laser_on]
        covered = np.zeros(self.beam_share.particle_count, dtype=bool)
        if len(lit_centers):
            covered[self.footprint.particles_within(lit_centers, self.beam_radius_m)[0]] = True
        if self._targetable is not None:
            covered &= self._targetable
        targets = np.flatnonzero(covered)  # sorted and unique, as np.unique gives them, without its sort
        if self.coax:  # where the mirror points at each observation, the laser on or off
            coax_particle, spot, coax_weight, _ = self.footprint.deposit_shares(observed)
        else:
            coax_particle, spot, coax_weight = np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)
        return MemberLookups(beam=BeamLookup(particle, share, _offsets(beam, steps * substeps), remainder),
                             active=within[keep], active_offsets=_offsets(at[keep], len(observed)), patch=patch,
                             targets=targets, coax_particle=coax_particle, coax_weight=coax_weight,
                             coax_offsets=_offsets(spot, len(observed)))

    def _allowed(self, particles):
        """Those of ``particles`` the task allows as targets."""
        return particles if self._targetable is None else particles[self._targetable[particles]]

    def _store(self, member):
        plan, lookups = self._plans[member], self._lookups[member]
        steps = plan.steps
        self.centers_m[member, :steps] = plan.centers_m
        self.centers_m[member, steps:] = plan.centers_m[-1, -1]
        self.laser_on[member, :steps] = plan.laser_on
        self.laser_on[member, steps:] = False
        self.lit_share[member, :steps] = plan.laser_on if plan.lit_share is None else plan.lit_share
        self.lit_share[member, steps:] = 0.0
        self.observed_centers_m[member, :steps + 1] = plan.observed_centers_m
        self.observed_centers_m[member, steps + 1:] = plan.observed_centers_m[-1]
        self.features[member, :steps + 1] = plan.features
        self.features[member, steps + 1:] = plan.features[-1]
        if lookups is not None:
            patch = lookups.patch
            if patch.ndim == 1:
                self.patch_particles[member] = patch
            else:
                self.patch_particles[member, :steps + 1] = patch
                self.patch_particles[member, steps + 1:] = patch[-1]

    def _join(self):
        """The members' lookups as one batch table each (members' rows one after the
        other, their offsets shifted to match); the beam's heat goes to the beam share."""
        beams = [lookups.beam for lookups in self._lookups]
        self._join_coax()
        if not self.beam_moves:
            self.beam_share.load(beams)
            if self._joined_still is not None and all(a is b for a, b in zip(self._joined_still, self._lookups)):
                return  # the same lookups as the last join: the same tables
            self._joined_still = tuple(self._lookups)
            self._still_active = (np.concatenate([lookups.active for lookups in self._lookups]),
                                  np.repeat(self._members, [len(lookups.active) for lookups in self._lookups]))
            self._still_patch = _read_only(np.stack([lookups.patch for lookups in self._lookups]))
            return
        self.beam_share.load(beams, self.laser_on.shape[1] * self.substeps)
        columns = self.observed_centers_m.shape[1]
        self._active_offsets = np.empty((self.size, columns + 1), dtype=np.int64)
        start = 0
        for member, lookups in enumerate(self._lookups):
            own = lookups.active_offsets
            self._active_offsets[member, :len(own)] = own + start
            self._active_offsets[member, len(own):] = own[-1] + start  # past the member's end: no rows
            start += len(lookups.active)
        self._active_particle = np.concatenate([lookups.active for lookups in self._lookups])

    def _join_coax(self):
        """The members' coaxial rows as one table: ``coax_rows`` ``(B, C, 2)``, the (start,
        stop) rows of ``coax_particle`` and ``coax_weight`` at each of C observations (one
        for a still beam; a member's past its own end repeat its last)."""
        columns = 1 if not self.beam_moves else self.observed_centers_m.shape[1]
        self.coax_rows = np.zeros((self.size, columns, 2), dtype=np.int64)
        start = 0
        for member, lookups in enumerate(self._lookups):
            own = lookups.coax_offsets + start
            count = len(own) - 1
            self.coax_rows[member, :count, 0], self.coax_rows[member, :count, 1] = own[:-1], own[1:]
            self.coax_rows[member, count:] = self.coax_rows[member, count - 1]
            start += len(lookups.coax_particle)
        self.coax_particle = np.concatenate([lookups.coax_particle for lookups in self._lookups])
        self.coax_weight = np.concatenate([lookups.coax_weight for lookups in self._lookups])

    # ------------------------------------------------------------------ queries
    def targets(self, member):
        """``member``'s target particles: those whose centres the lit beam passes within
        its radius of at some substep, of the particles the task allows (sorted, unique)."""
        return self._lookups[member].targets

    def deposit(self, steps: np.ndarray, substep: int, power_w: np.ndarray) -> LaserDeposit:
        """The absorbed heat of every member at ``substep`` of its step ``steps[b]``, each
        beam carrying ``power_w[b]`` W (built by the beam share: a still beam's is one
        object whose power is rewritten in place). Where a member's laser is off there,
        its rows are the footprint's at the beam's position all the same, looked up now
        (the loaded tables hold none: a step deposits nothing there)."""
        columns = steps * self.substeps + substep
        if not self.beam_moves:
            return self.beam_share.deposit(columns, power_w)
        dark = {}
        for member in np.flatnonzero(~self.laser_on[self._members, steps, substep]):
            if steps[member] < self._plans[member].steps:
                particle, _, share, remainder = self.footprint.deposit_shares(
                    self.centers_m[member, steps[member], substep][None, :])
                dark[int(member)] = BeamLookup(particle, share, None, remainder)
        return self.beam_share.deposit(columns, power_w, dark)

    def patch_particles_at(self, step_count):
        """The camera patch's particles of every member after ``step_count`` steps,
        ``(B, P²)`` (read-only; a still beam's are the same at every step)."""
        if not self.beam_moves:
            # an unpickled schedule's copy comes back writable: to numba another type to compile for (14 s)
            self._still_patch.flags.writeable = False
            return self._still_patch
        steps = np.minimum(step_count, self.patch_particles.shape[1] - 1)
        patch = self.patch_particles[self._members, steps]
        patch.flags.writeable = False  # as the still beam's: to numba another flag is another type to compile for
        return patch

    def mark_active(self, active, step_count):
        """``active`` ``(N, B)``: the particles under each member's lit beam at its
        observation after ``step_count`` steps (for a still beam, at the start)."""
        active[...] = False
        if not self.beam_moves:
            active[self._still_active] = True
            return
        mark_rows(active, self._active_offsets, np.minimum(step_count, self._active_offsets.shape[1] - 2),
                  self._active_particle)
