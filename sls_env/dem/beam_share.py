"""How much of each batch member's beam its bed takes, and where the rest goes.

A member's particle i absorbs ``share_i · field_i · gain · scale · P`` W of a beam
commanded to P W: ``share_i`` the footprint's absorbed share at the beam's position
(:meth:`~sls_env.dem.laser.BeamFootprint.deposit_shares`), ``field_i`` the member's
uneven bed (a multiplier of its absorptance, 1 for an even bed), ``gain`` the power the
laser delivers per watt commanded and ``scale`` the member's factor on the scene's
absorptance. :class:`BeamShare` holds all of these per member, as the simulator holds
each member's conductivity scale, builds the :class:`~sls_env.dem.laser.LaserDeposit`
of every interval from the lookups a caller made once per episode, and books the light
the particles did not take.

A measured absorptance A cannot pass 1, so on a bed whose absorptance is measured (the
depth absorption's) neither ``scale`` nor ``scale · field`` may exceed 1/A
(:func:`highest_absorption_scale`). A calibrated absorbed fraction (the paper's
monolayer) is a fit, not an absorptance, and bounds neither.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numba import njit

from .laser import LaserDeposit

if TYPE_CHECKING:
    from .energy import EnergyLedger
    from .scene import Scene


def highest_absorption_scale(absorptance: float | None) -> float:
    """The largest factor a bed's absorptance may be multiplied by (dimensionless): 1/A
    for a measured absorptance A (the absorbed light cannot exceed the delivered),
    unbounded for None, a bed whose absorbed fraction is a fit."""
    return math.inf if absorptance is None else 1.0 / absorptance


def measured_absorptance(scene: Scene) -> float | None:
    """The scene's measured absorptance A (its depth absorption's), or None where its
    absorbed fraction is a calibration scalar."""
    return scene.depth_absorption.absorptance if "depth_absorption" in scene.effects else None


class BeamLookup(NamedTuple):
    """One member's beam heat for its whole episode, as the footprint gave it: rows
    ``offsets[c]`` to ``offsets[c + 1]`` of ``particle`` and ``share`` at column
    ``c = step · substeps + substep`` (a still beam: one column; none where the laser
    does not fire, which deposits nothing there), and ``remainder``, the
    shares of each column's beam the particles do not take, ``(2, columns)``, or None
    for a footprint that books none."""

    particle: np.ndarray
    share: np.ndarray
    offsets: np.ndarray
    remainder: np.ndarray | None = None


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


class BeamShare:
    """The absorbed share of ``members`` beams on one bed of ``particle_count`` particles
    (see the module docstring). ``absorptance`` is the bed's measured one (None: a
    calibrated fraction); ``ledger`` the simulator's books, into which
    :meth:`close_step` books what the particles did not take (None: nothing is booked)."""

    def __init__(self, members: int, particle_count: int, absorptance: float | None = None,
                 ledger: EnergyLedger | None = None) -> None:
        self.members = int(members)
        self.particle_count = int(particle_count)
        self.highest_scale = highest_absorption_scale(absorptance)
        self._ledger = ledger
        self._member_index = np.arange(self.members)
        self._gain = np.ones(self.members)
        self._absorption_scale = np.ones(self.members)
        self._scale = np.ones(self.members)  # gain × absorption scale
        self._fields: np.ndarray | None = None  # (B, N) while some member's bed is uneven
        self._still: LaserDeposit | None = None
        self._offsets = self._particle = self._share = self._remainder = None
        self._taken_before_j: np.ndarray | None = None
        self._books = False  # whether the loaded lookups carry remainder shares for a ledger
        self._loaded: tuple | None = None  # the moving beam's lookups and columns the tables were joined from

    # ------------------------------------------------------------------ per member
    @property
    def fields(self) -> np.ndarray | None:
        """Each member's multiplier of every particle's absorbed share, ``(B, N)``
        (read-only), or None while every member's bed has been even."""
        if self._fields is None:
            return None
        view = self._fields.view()
        view.flags.writeable = False
        return view

    def set_scale(self, power_gain: np.ndarray, absorption_scale: np.ndarray) -> None:
        """Every member's power gain and absorption scale, ``(B,)`` each (dimensionless).
        A scale past :attr:`highest_scale` is refused."""
        gain = np.array(power_gain, dtype=float)
        scale = np.array(absorption_scale, dtype=float)
        if gain.shape != (self.members,) or scale.shape != (self.members,):
            raise ValueError(f"power_gain and absorption_scale must have shape ({self.members},), one per member; "
                             f"got {gain.shape} and {scale.shape}")
        if np.any(scale > self.highest_scale):
            raise ValueError(f"absorption_scale may be at most {self.highest_scale:.4g} on this bed (the absorbed "
                             f"light cannot exceed the delivered), got {scale.max():g}")
        self._gain, self._absorption_scale = gain, scale
        self._scale = gain * scale

    def set_field(self, member: int, field: np.ndarray | None) -> None:
        """``member``'s uneven bed, ``(N,)`` multipliers of its absorbed shares (None: an
        even bed), set after its :meth:`set_scale`: on a bed of measured absorptance the
        field is cut where it would lift a particle's absorptance A · scale · field past 1."""
        if field is None and self._fields is None:
            return
        if self._fields is None:
            self._fields = np.ones((self.members, self.particle_count))
        row = self._fields[member]
        row[...] = 1.0 if field is None else field
        if field is not None and math.isfinite(self.highest_scale):
            np.minimum(row, self.highest_scale / float(self._absorption_scale[member]), out=row)

    # ------------------------------------------------------------------ deposits
    def load(self, lookups: Sequence[BeamLookup], columns: int | None = None) -> None:
        """Every member's :class:`BeamLookup` for its episode, in member order, their
        shares multiplied by the members' fields as they are now. ``columns``: the
        columns of the longest episode (members' tables past their own end are empty);
        None for a still beam, whose one column's deposit is then one object whose power
        :meth:`deposit` rewrites in place (an integrator may keep its arrays packed).

        Lookups that are the very ones of the last load, on even beds, join to the same
        tables, which are then kept (a fixed path's resets and a still beam's at the same
        centre hand the same lookups back; a still beam keeps its deposit object)."""
        if self._fields is None and self._loaded is not None:
            last, last_columns = self._loaded
            if last_columns == columns and len(last) == len(lookups) and all(
                    a is b for a, b in zip(last, lookups)):
                return
        self._loaded = None
        share = np.concatenate([self._field_share(member, lookup) for member, lookup in enumerate(lookups)])
        particle = np.concatenate([lookup.particle for lookup in lookups])
        books = lookups[0].remainder is not None
        self._books = self._ledger is not None and books
        self._offsets = self._particle = self._share = self._remainder = None
        if columns is None:
            member = np.repeat(self._member_index, [len(lookup.particle) for lookup in lookups])
            remainder = np.concatenate([lookup.remainder for lookup in lookups], axis=1) if books else None
            self._still = LaserDeposit(particle, member, share, np.zeros(self.members), remainder)
            if self._fields is None:
                self._loaded = (tuple(lookups), columns)
            return
        self._still = None
        self._offsets = np.empty((self.members, columns + 1), dtype=np.int64)
        start = 0
        for member, lookup in enumerate(lookups):
            self._offsets[member, :len(lookup.offsets)] = lookup.offsets + start
            self._offsets[member, len(lookup.offsets):] = lookup.offsets[-1] + start  # past its end: no rows
            start += len(lookup.particle)
        self._particle, self._share = particle, share
        if books:
            # (2, B, columns); past a member's end no beam fires, and nothing is booked
            self._remainder = np.zeros((2, self.members, columns))
            for member, lookup in enumerate(lookups):
                self._remainder[:, member, :lookup.remainder.shape[1]] = lookup.remainder
        if self._fields is None:
            self._loaded = (tuple(lookups), columns)

    def _field_share(self, member: int, lookup: BeamLookup) -> np.ndarray:
        if self._fields is None:
            return lookup.share
        return lookup.share * self._fields[member][lookup.particle]

    def deposit(self, column: np.ndarray | None, power_w: np.ndarray,
                looked_up: dict[int, BeamLookup] | None = None) -> LaserDeposit:
        """The absorbed heat of every member at its ``column[b]`` of the loaded lookups,
        each beam carrying ``power_w[b]`` W (already × gain × scale: see
        :meth:`open_step`). A still beam ignores ``column`` (None will do).
        ``looked_up`` maps members to footprint rows that stand instead of their
        column's (``offsets`` unused), the members' fields applied here as :meth:`load`
        applies them."""
        if self._still is not None:
            self._still.power_w[...] = power_w
            return self._still
        rows, share = gather_deposit(self._offsets, column, self._particle, self._share)
        remainder = None if self._remainder is None else self._remainder[:, self._member_index, column]
        if looked_up:
            rows, share, remainder = self._replaced(rows, share, remainder, looked_up)
        return LaserDeposit.from_rows(rows, share, power_w, remainder)

    def _replaced(self, rows, share, remainder, looked_up):
        """The gathered rows with those of the members in ``looked_up`` replaced by its
        rows, member by member as :func:`gather_deposit` orders them."""
        kept = ~np.isin(rows[1], list(looked_up))
        parts_rows, parts_share = [rows[:, kept]], [share[kept]]
        for member, lookup in looked_up.items():
            parts_rows.append(np.stack([lookup.particle, np.full(len(lookup.particle), member)]))
            parts_share.append(self._field_share(member, lookup))
            if remainder is not None:  # a fresh array: the tables' fancy-indexed columns
                remainder[:, member] = lookup.remainder[:, 0]
        rows = np.ascontiguousarray(np.concatenate(parts_rows, axis=1), dtype=np.int64)
        order = np.argsort(rows[1], kind="stable")
        return np.ascontiguousarray(rows[:, order]), np.concatenate(parts_share)[order], remainder

    def path_tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None] | None:
        """A moving beam's tables as :meth:`deposit` reads them, for a caller that gathers
        its deposits in a compiled call of its own (:func:`gather_deposit`):
        ``(offsets, particle, share, remainder)``, ``remainder`` ``(2, B, columns)`` or
        None, the arrays of the last :meth:`load`; None for a still beam."""
        if self._still is not None or self._offsets is None:
            return None
        return self._offsets, self._particle, self._share, self._remainder

    def still_arrays(self) -> tuple[LaserDeposit, np.ndarray, np.ndarray] | None:
        """A still beam's deposit with each member's gain × absorption scale and gain,
        ``(B,)`` each, for a caller that computes :meth:`open_step`, :meth:`deposit` and
        :meth:`close_step` in a compiled call of its own (the deposit's powers written in
        place, as :meth:`deposit` writes them); None for a moving beam, or where
        :meth:`close_step` books a remainder. The arrays are those of the last
        :meth:`load` and :meth:`set_scale`."""
        if self._still is None or self._books or self._still.remainder is not None:
            return None
        return self._still, self._scale, self._gain

    # ------------------------------------------------------------------ books
    def open_step(self, power_w: np.ndarray) -> np.ndarray:
        """Open a control step at the commanded ``power_w`` ``(B,)``: note the books before
        its deposits (see :meth:`close_step`) and return the power each member's bed would
        take at a share of 1, W (the commanded power × gain × absorption scale), which :meth:`deposit` takes."""
        if self._books:
            ledger = self._ledger
            self._taken_before_j = ledger.laser_j + ledger.beam_remainder_j.sum(axis=0)
        return power_w * self._scale

    def close_step(self, lit_substeps: np.ndarray, power_w: np.ndarray, substep_s: float) -> np.ndarray:
        """The energy each member's laser delivered over the control step opened by
        :meth:`open_step`, J: ``lit_substeps`` ``(B,)`` substeps of ``substep_s`` s each
        with the beam on (a substep lit in part counts for its lit share), at the
        commanded ``power_w`` × gain. The footprint's remainder shares were booked at the
        absorbed power, while the absorption scale and the field change what the
        particles take without re-tracing the rays: what the bed did not take of the
        delivered energy is booked as reflected."""
        delivered_j = lit_substeps * power_w * self._gain * substep_s
        if self._books:
            ledger = self._ledger
            taken_j = ledger.laser_j + ledger.beam_remainder_j.sum(axis=0) - self._taken_before_j
            ledger.beam_remainder_j[0] += delivered_j - taken_j
        return delivered_j

