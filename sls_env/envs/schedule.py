"""Every batch member's beam schedule, looked up once when its episode starts.

A task's :class:`~sls_env.tasks.protocol.EpisodePlan` says where the beam is at every
control step and beam substep and whether it may fire there. Stepping needs, at each
substep, the particles the beam heats and their absorbed shares; each observation, the
particles under the lit beam and the camera patch's particles; the reward, the
episode's targets. All of these follow from the plan alone, so they are looked up here
when an episode starts, one grid query each for the whole episode, and kept read-only:
a step only indexes them. A beam that never moves (``task.beam_moves`` false) stands at
one place in every episode, and its lookups are made once, at construction.

Member tables are padded to the longest episode of the batch: a member indexed past its
own end reads its last entry (an empty deposit, for a moving beam's heat).
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from ..dem.laser import LaserDeposit
from ..tasks.observation import patch_offsets_m


def _read_only(array):
    array = np.ascontiguousarray(array)
    array.flags.writeable = False
    return array


def _offsets(groups, count):
    """``(count + 1,)`` row offsets of rows grouped by ``groups`` (non-decreasing, as the
    footprint's queries return them, beam by beam)."""
    return np.searchsorted(groups, np.arange(count + 1))


class MemberLookups(NamedTuple):
    """One member's lookups for its whole episode (read-only arrays). The beam's heat:
    rows ``deposit_offsets[c]`` to ``deposit_offsets[c + 1]`` of ``particle`` and
    ``share`` (the footprint's absorbed shares, before the member's field) at column
    ``c = step · substeps + substep``; ``active`` likewise by observation (``active_offsets``,
    None for a still beam, whose active particles are all of ``active``); ``patch`` the
    camera patch's particles, ``(S + 1, P²)`` (``(P²,)`` for a still beam); ``targets``
    sorted and unique; ``remainder`` the shares of each column's beam the particles do
    not take (reflected, absorbed by the substrate), ``(2, columns)``, or None for a
    footprint that books none (:meth:`~sls_env.dem.laser.BeamFootprint.deposit_shares`)."""

    particle: np.ndarray
    share: np.ndarray
    deposit_offsets: np.ndarray
    active: np.ndarray
    active_offsets: np.ndarray
    patch: np.ndarray
    targets: np.ndarray
    remainder: np.ndarray = None


@njit(cache=True, nogil=True)
def gather_deposit(offsets, column, particle, share):
    """Rows ``offsets[b, column[b]]`` to ``offsets[b, column[b] + 1]`` of every member b:
    ``(2, n)`` (particle, member) rows and their ``(n,)`` shares, member by member."""
    members = offsets.shape[0]
    total = 0
    for b in range(members):
        total += offsets[b, column[b] + 1] - offsets[b, column[b]]
    rows = np.empty((2, total), np.int64)
    shares = np.empty(total)
    k = 0
    for b in range(members):
        for r in range(offsets[b, column[b]], offsets[b, column[b] + 1]):
            rows[0, k] = particle[r]
            rows[1, k] = b
            shares[k] = share[r]
            k += 1
    return rows, shares


@njit(cache=True, nogil=True)
def mark_rows(mask, offsets, column, particle):
    """``mask[particle[r], b] = True`` for the rows of every member b at ``column[b]``
    (the layout of :func:`gather_deposit`)."""
    for b in range(offsets.shape[0]):
        for r in range(offsets[b, column[b]], offsets[b, column[b] + 1]):
            mask[particle[r], b] = True


class BeamSchedule:
    """The plans of a batch's members and every lookup they need (see the module
    docstring). ``footprint`` is the bed's :class:`~sls_env.dem.laser.BeamFootprint`,
    ``patch_offsets_m`` the camera patch's ``(P², 2)`` sample offsets from the beam
    centre, m."""

    def __init__(self, footprint, beam_radius_m, beam_moves, patch_offsets_m, batch_size, substeps, features,
                 targetable=None):
        self.footprint = footprint
        self._targetable = None if targetable is None else np.asarray(targetable, dtype=bool)
        self.beam_radius_m = float(beam_radius_m)
        self.beam_moves = bool(beam_moves)
        self.size = batch_size
        self.substeps = substeps
        self._patch_offsets_m = patch_offsets_m
        self._members = np.arange(batch_size)
        self._plans = [None] * batch_size
        self._fields = [None] * batch_size
        self._lookups = [None] * batch_size
        self._still = None  # a still beam's centre and its lookups with the laser on
        self._allocate(1, features)

    @classmethod
    def for_task(cls, task, footprint, batch_size, substeps, particles):
        """An empty schedule for ``batch_size`` members of ``task`` on the bed of ``footprint``
        (``particles``: the bed's, of which the task says which may be targets)."""
        return cls(footprint, task.beam_radius_m, task.beam_moves, patch_offsets_m(task.beam_radius_m), batch_size,
                   substeps, len(task.path_features), task.targetable(particles))

    # ------------------------------------------------------------------ set-up
    def _allocate(self, steps, features):
        """Room for every member's plan of up to ``steps`` steps."""
        size, substeps = self.size, self.substeps
        self.centers_m = np.zeros((size, steps, substeps, 2))
        self.laser_on = np.zeros((size, steps, substeps), dtype=bool)
        self.observed_centers_m = np.zeros((size, steps + 1, 2))
        self.features = np.zeros((size, steps + 1, features), dtype=np.float32)
        self.patch_particles = np.zeros((size, steps + 1, len(self._patch_offsets_m)), dtype=np.int64)
        for member, plan in enumerate(self._plans):
            if plan is not None:
                self._store(member)

    def start(self, plans, fields):
        """New episodes for some members: ``plans`` and ``fields`` map each to its
        :class:`~sls_env.tasks.protocol.EpisodePlan` and its absorbed-share multipliers
        ``(N,)`` (None: an even bed)."""
        for member, plan in plans.items():
            self._plans[member] = plan
            self._fields[member] = fields[member]
            lookups = self._still_lookups(plan) if not self.beam_moves else self._path_lookups(plan)
            self._lookups[member] = MemberLookups(*(None if value is None else _read_only(value) for value in lookups))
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
            self._still = (center.copy(), MemberLookups(
                particle=particle, share=share, deposit_offsets=np.array([0, len(particle)]), active=within,
                active_offsets=None, patch=patch, targets=self._allowed(np.unique(within)), remainder=remainder))
        lookups = self._still[1]
        return lookups._replace(active=lookups.active if plan.laser_on[0, 0] else lookups.active[:0],
                                targets=lookups.targets if plan.laser_on.any() else lookups.targets[:0])

    def _path_lookups(self, plan):
        steps, substeps = plan.laser_on.shape
        particle, beam, share, remainder = self.footprint.deposit_shares(plan.centers_m.reshape(-1, 2))
        observed = plan.observed_centers_m
        # the laser may fire at an observation's position during the step just taken
        # (its last substep) or, at the start, the first
        lit = np.concatenate([plan.laser_on[:1, 0], plan.laser_on[:, -1]])
        within, at = self.footprint.particles_within(observed, self.beam_radius_m)
        keep = lit[at]
        patch = self.footprint.nearest_particles(
            (observed[:, None, :] + self._patch_offsets_m[None, :, :]).reshape(-1, 2)).reshape(len(observed), -1)
        lit_centers = plan.centers_m[plan.laser_on]
        targets = self._allowed(np.unique(self.footprint.particles_within(lit_centers, self.beam_radius_m)[0])
                                if len(lit_centers) else np.empty(0, dtype=np.int64))
        return MemberLookups(particle=particle, share=share, deposit_offsets=_offsets(beam, steps * substeps),
                             active=within[keep], active_offsets=_offsets(at[keep], len(observed)), patch=patch,
                             targets=targets, remainder=remainder)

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
        other, their offsets shifted to match)."""
        if not self.beam_moves:
            particle = np.concatenate([lookups.particle for lookups in self._lookups])
            member = np.repeat(self._members, [len(lookups.particle) for lookups in self._lookups])
            share = np.concatenate([self._field_share(b, lookups) for b, lookups in enumerate(self._lookups)])
            remainder = (None if self._lookups[0].remainder is None else
                         np.concatenate([lookups.remainder for lookups in self._lookups], axis=1))
            self._still_deposit = LaserDeposit(particle, member, share, np.zeros(self.size), remainder)
            self._still_active = (np.concatenate([lookups.active for lookups in self._lookups]),
                                  np.repeat(self._members, [len(lookups.active) for lookups in self._lookups]))
            self._still_patch = _read_only(np.stack([lookups.patch for lookups in self._lookups]))
            return
        columns = self.laser_on.shape[1] * self.substeps
        self._deposit_offsets = self._joined_offsets("deposit_offsets", "particle", columns)
        self._deposit_particle = np.concatenate([lookups.particle for lookups in self._lookups])
        self._deposit_share = np.concatenate([self._field_share(b, lookups) for b, lookups in enumerate(self._lookups)])
        self._active_offsets = self._joined_offsets("active_offsets", "active", self.observed_centers_m.shape[1])
        self._active_particle = np.concatenate([lookups.active for lookups in self._lookups])
        self._deposit_remainder = None
        if self._lookups[0].remainder is not None:
            # (2, B, columns); past a member's end no beam fires, and nothing is booked
            self._deposit_remainder = np.zeros((2, self.size, columns))
            for member, lookups in enumerate(self._lookups):
                self._deposit_remainder[:, member, :lookups.remainder.shape[1]] = lookups.remainder

    def _joined_offsets(self, key, rows, columns):
        joined = np.empty((self.size, columns + 1), dtype=np.int64)
        start = 0
        for member, lookups in enumerate(self._lookups):
            own = getattr(lookups, key)
            joined[member, :len(own)] = own + start
            joined[member, len(own):] = own[-1] + start  # past the member's end: no rows
            start += len(getattr(lookups, rows))
        return joined

    def _field_share(self, member, lookups):
        field = self._fields[member]
        return lookups.share if field is None else lookups.share * field[lookups.particle]

    # ------------------------------------------------------------------ queries
    def targets(self, member):
        """``member``'s target particles: those whose centres the lit beam passes within
        its radius of at some substep, of the particles the task allows (sorted, unique)."""
        return self._lookups[member].targets

    @property
    def books_remainder(self):
        """Whether the deposits carry the shares the particles do not take (the depth
        footprint's reflected and transmitted light) for the energy books."""
        if not self.beam_moves:
            return self._still_deposit.remainder is not None
        return self._deposit_remainder is not None

    def deposit(self, steps, substep, power_w):
        """The absorbed heat of every member at ``substep`` of its step ``steps[b]``, each
        beam carrying ``power_w[b]`` W. A still beam's deposit is one object whose power
        is rewritten in place (an integrator may then keep its arrays packed)."""
        if not self.beam_moves:
            self._still_deposit.power_w[...] = power_w
            return self._still_deposit
        column = steps * self.substeps + substep
        rows, share = gather_deposit(self._deposit_offsets, column, self._deposit_particle, self._deposit_share)
        remainder = None if self._deposit_remainder is None else self._deposit_remainder[:, self._members, column]
        return LaserDeposit.from_rows(rows, share, power_w, remainder)

    def patch_particles_at(self, step_count):
        """The camera patch's particles of every member after ``step_count`` steps,
        ``(B, P²)`` (read-only; a still beam's are the same at every step)."""
        if not self.beam_moves:
            return self._still_patch
        steps = np.minimum(step_count, self.patch_particles.shape[1] - 1)
        return self.patch_particles[self._members, steps]

    def mark_active(self, active, step_count):
        """``active`` ``(N, B)``: the particles under each member's lit beam at its
        observation after ``step_count`` steps (for a still beam, at the start)."""
        active[...] = False
        if not self.beam_moves:
            active[self._still_active] = True
            return
        mark_rows(active, self._active_offsets, np.minimum(step_count, self._active_offsets.shape[1] - 2),
                  self._active_particle)
