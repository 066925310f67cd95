"""The thermal right-hand side of a scene, assembled once from the effects it names.

    C_i dT_i/dt = −Σ_j G_ij (T_i − T_j)              conduction          (eqs. 7, 9)
                 + g_i (T_b − T_i)                   wall_conduction     (eq. 11)
                 + h A_i (T_a − T_i)                 convection          (eq. 12)
                 + ζ σ A_i (T_a⁴ − T_i⁴)             radiation           (eq. 12)
                 + Q_i                               laser               (eq. 13)

All linear terms are folded into one sparse matrix and one constant vector at set-up,
so a step of a static bed is one sparse product plus the terms that are switched on.
Temperatures are ``(N, B)``: B batch members share the bed and its operator.

Two backends evaluate it: ``"compiled"`` (the default) hands the explicit schemes the
packed arrays of :meth:`HeatModel.kernel_arguments` for the kernels of
:mod:`sls_env.dem.kernels`; ``"numpy"`` keeps every scheme on the array expressions
below, the reference the kernels are tested against.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .constants import STEFAN_BOLTZMANN_W_M2K4
from .energy import FLOW_EFFECTS
from .kernels import NO_BOUNDARY_SLOT
from .laser import LaserDeposit
from .validation import require_choice, require_non_negative, require_positive

BACKENDS = ("compiled", "numpy")
"""How the explicit schemes evaluate a heat model: numba kernels, or numpy expressions."""


@dataclass(frozen=True)
class ThermalSurroundings:
    """What the bed exchanges heat with: the bounding planes and the chamber above it."""

    wall_temperature_k: float
    ambient_temperature_k: float
    wall_conductance_w_k: float = 2.8e-5
    convection_coefficient_w_m2k: float = 10.0

    def __post_init__(self):
        require_positive("wall_temperature_k", self.wall_temperature_k, "K")
        require_positive("ambient_temperature_k", self.ambient_temperature_k, "K")
        require_non_negative("wall_conductance_w_k", self.wall_conductance_w_k, "W/K")
        require_non_negative("convection_coefficient_w_m2k", self.convection_coefficient_w_m2k, "W/(m²·K)")


class HeatModel:
    """Heat rates, stability bound and boundary flows of one static conductance graph.

    Pass ``None`` for the parts of an effect that is off: nothing of it is assembled or
    evaluated afterwards (a scene without radiation never computes T⁴).
    """

    def __init__(
        self,
        heat_capacity_j_k,
        laplacian=None,
        wall_conductance_w_k=None,
        exposed_area_m2=None,
        surroundings=None,
        convection=False,
        radiation=False,
        emissivity=0.0,
        backend="compiled",
    ):
        self.backend = require_choice("backend", backend, BACKENDS)
        self._kernel_arguments = None
        self.heat_capacity_j_k = np.asarray(heat_capacity_j_k, dtype=float)
        count = self.heat_capacity_j_k.shape[0]
        boundary = np.zeros(count)  # heat-transfer coefficients to fixed temperatures, W/K
        constant = np.zeros(count)
        self._wall = None
        self._convection = None
        self._radiation = None
        self.laplacian = laplacian
        # Boundary terms act on few particles in a 3D bed (the walls' layer, the top
        # surface): each keeps its own index set, so its cost follows its size, not N's.
        if wall_conductance_w_k is not None and np.any(wall_conductance_w_k > 0):
            g = np.asarray(wall_conductance_w_k, dtype=float)
            where = _index_of(g > 0)
            self._wall = (where, g[where], surroundings.wall_temperature_k)
            boundary += g
            constant += g * surroundings.wall_temperature_k
        surface = _index_of(exposed_area_m2 > 0) if exposed_area_m2 is not None else None
        if convection and exposed_area_m2 is not None:
            conductance = surroundings.convection_coefficient_w_m2k * exposed_area_m2
            self._convection = (surface, conductance[surface], surroundings.ambient_temperature_k)
            boundary += conductance
            constant += conductance * surroundings.ambient_temperature_k
        if radiation and exposed_area_m2 is not None:
            coefficient = emissivity * STEFAN_BOLTZMANN_W_M2K4 * exposed_area_m2
            self._radiation = (surface, coefficient[surface][:, None], surroundings.ambient_temperature_k**4)
        diagonal = boundary + (laplacian.diagonal() if laplacian is not None else 0.0)
        matrix = -sp.diags(boundary)
        if laplacian is not None:
            matrix = matrix - laplacian
        self._matrix = matrix.tocsr() if np.any(diagonal) else None
        held = _index_of(constant != 0)
        self._constant = (held, constant[held][:, None]) if np.any(constant) else None
        self._inverse_capacity = 1.0 / self.heat_capacity_j_k[:, None]
        self._linear_limit_s = self._monotone_limit(diagonal)
        if self._radiation is not None:
            # the radiative part of the bound changes with T only on the surface; the
            # rest of the bed's bound is fixed and found once
            off_surface = np.ones(count, dtype=bool)
            off_surface[surface] = False
            self._off_surface_limit_s = self._monotone_limit(np.where(off_surface, diagonal, 0.0))
            radiating = np.flatnonzero(~off_surface & ((diagonal > 0) | (4.0 * emissivity * exposed_area_m2 > 0)))
            self._surface_diagonal = diagonal[radiating]
            self._surface_four_coefficient = 4.0 * emissivity * STEFAN_BOLTZMANN_W_M2K4 * exposed_area_m2[radiating]
            self._surface_capacity = self.heat_capacity_j_k[radiating]
        self._set_booked_rows()

    @property
    def radiates(self):
        return self._radiation is not None

    def heat_rate_w(self, temperature_k, laser_w=None):
        """Net heat flow into every particle, W, shape ``(N, B)``."""
        if self._matrix is None:
            rate = np.zeros_like(temperature_k)
        elif temperature_k.shape[1] == 1:
            rate = (self._matrix @ temperature_k[:, 0])[:, None]  # scipy's single-vector kernel
        else:
            rate = self._matrix @ temperature_k
        if self._constant is not None:
            where, values = self._constant
            rate[where] += values
        if isinstance(laser_w, LaserDeposit):
            laser_w.add_to(rate)
        elif laser_w is not None:
            rate += laser_w
        if self._radiation is not None:
            where, coefficient, ambient_fourth = self._radiation
            rate[where] += coefficient * (ambient_fourth - temperature_k[where] ** 4)
        return rate

    def temperature_rate_k_s(self, temperature_k, laser_w=None):
        rate = self.heat_rate_w(temperature_k, laser_w)
        rate *= self._inverse_capacity
        return rate

    def stability_limit_s(self, temperature_k):
        """Largest forward-Euler step that keeps every update a convex combination
        (Gershgorin, Δt ≤ min_i C_i / (Σ_j G_ij + g_i + h A_i + 4ζσA_i T_i³)): stable,
        and no new extrema (the discrete maximum principle). For a batch, the smallest
        of :meth:`member_stability_limits_s`."""
        return float(np.min(self.member_stability_limits_s(temperature_k)))

    def member_stability_limits_s(self, temperature_k):
        """:meth:`stability_limit_s` of each batch member on its own, ``(B,)``: what a
        scheme that sizes its steps per member (RKL2's stage count) needs, so that a
        member's trajectory does not depend on the others in its batch."""
        members = temperature_k.shape[1]
        if self._radiation is None:
            return np.full(members, self._linear_limit_s)
        if not self._surface_diagonal.size:
            return np.full(members, self._off_surface_limit_s)
        where, _, ambient_fourth = self._radiation
        # T³ at the member's hottest surface particle, or the ambient if that is hotter,
        # bounds the radiative stiffness of every particle, above and below ambient: one
        # reduction instead of a per-particle one, at the price of a slightly shorter step
        hottest = np.maximum(np.max(temperature_k[where], axis=0), ambient_fourth**0.25)
        rates = (self._surface_diagonal[:, None] + self._surface_four_coefficient[:, None] * hottest**3) / self._surface_capacity[:, None]
        return np.minimum(1.0 / np.max(rates, axis=0), self._off_surface_limit_s)

    def boundary_heat_w(self, temperature_k):
        """Heat entering the bed through each boundary effect, W per batch member."""
        flows = self.linear_boundary_heat_w(temperature_k)
        if self._radiation is not None:
            flows["radiation"] = self.radiation_heat_w(temperature_k)
        return flows

    def linear_boundary_heat_w(self, temperature_k):
        """The boundary flows that are affine in T (walls, convection), W per batch member.
        Being affine, their value at the time-averaged temperature is their time average,
        which is how the implicit and exponential schemes book them."""
        flows = {}
        if self._wall is not None:
            where, g, wall_k = self._wall
            flows["wall_conduction"] = g.sum() * wall_k - g @ temperature_k[where]
        if self._convection is not None:
            where, conductance, ambient_k = self._convection
            flows["convection"] = conductance.sum() * ambient_k - conductance @ temperature_k[where]
        return flows

    def radiation_heat_w(self, temperature_k):
        """Σ ζσA_i (T_a⁴ − T_i⁴), W per batch member (zero without radiation)."""
        if self._radiation is None:
            return np.zeros(temperature_k.shape[1:])
        where, coefficient, ambient_fourth = self._radiation
        return coefficient[:, 0].sum() * ambient_fourth - coefficient[:, 0] @ temperature_k[where] ** 4

    def radiation_jacobian_w_k(self, temperature_k):
        """∂/∂T_i of particle i's radiative loss, 4ζσA_i T_i³ in W/K, ``(N, B)``: the slope
        of the Newton linearisation T⁴ ≈ 4Tₙ³T − 3Tₙ⁴. Zeros without radiation."""
        slope = np.zeros_like(temperature_k)
        if self._radiation is not None:
            where, coefficient, _ = self._radiation
            slope[where] = 4.0 * coefficient * temperature_k[where] ** 3
        return slope

    def linear_operator_w_k(self):
        """M (W/K, sparse CSR): the part of the heat rate that is linear in T, so that
        heat_rate = M·T + constant + laser + radiation. All zeros when nothing is linear."""
        if self._matrix is None:
            count = self.heat_capacity_j_k.shape[0]
            return sp.csr_matrix((count, count))
        return self._matrix

    @property
    def compiled(self):
        """Whether the explicit schemes run this model through the compiled kernels."""
        return self.backend == "compiled"

    def kernel_arguments(self):
        """The model as the arrays :mod:`sls_env.dem.kernels` takes (its docstring lists
        them), packed once. Terms that are off have zero coefficients or empty sets."""
        if self._kernel_arguments is None:
            self._kernel_arguments = self._pack()
        return self._kernel_arguments

    def _pack(self):
        count = self.heat_capacity_j_k.shape[0]

        def dense(where, values):
            full = np.zeros(count)
            full[where] = values
            return full

        wall = dense(*self._wall[:2]) if self._wall else np.zeros(count)
        convection = dense(*self._convection[:2]) if self._convection else np.zeros(count)
        if self._radiation is not None:
            where, coefficient, ambient_fourth = self._radiation
            radiation = dense(where, coefficient[:, 0])
            radiation_index = np.arange(count, dtype=np.uint32)[where]
            stability_rates = np.stack([self._surface_diagonal, self._surface_four_coefficient]) / self._surface_capacity
        else:
            radiation, ambient_fourth = np.zeros(count), 0.0
            radiation_index, stability_rates = np.empty(0, dtype=np.uint32), np.empty((2, 0))
        boundary = np.flatnonzero((wall > 0) | (convection > 0) | (radiation > 0))
        boundary_slot = np.full(count, NO_BOUNDARY_SLOT, dtype=np.uint32)
        boundary_slot[boundary] = np.arange(len(boundary), dtype=np.uint32)
        wall_k = float(self._wall[2]) if self._wall else 0.0
        ambient_k = float(self._convection[2]) if self._convection else (self._radiation[2] ** 0.25 if self._radiation else 0.0)
        scalars = np.array([
            wall_k,
            ambient_k,
            ambient_fourth,
            self._linear_limit_s,
            self._off_surface_limit_s if self._radiation is not None else self._linear_limit_s,
            1.0 if self._radiation is not None else 0.0,
            wall[boundary].sum(),
            convection[boundary].sum(),
        ], dtype=float)
        constant = wall[boundary] * wall_k + convection[boundary] * ambient_k
        return (
            *padded_rows(self._matrix, count),
            np.ascontiguousarray(self._inverse_capacity[:, 0]),
            boundary_slot,
            np.ascontiguousarray(np.stack([constant, wall[boundary], convection[boundary], radiation[boundary]], axis=1)),
            radiation_index,
            np.ascontiguousarray(stability_rates),
            scalars,
        )

    def _set_booked_rows(self):
        """``booked_rows``: the rows of :data:`~sls_env.dem.energy.FLOW_EFFECTS` this
        model's boundary terms book heat into; ``booked_rows_with_laser`` adds the
        laser's, which belongs to the source, not the model."""
        terms = {"wall_conduction": self._wall, "convection": self._convection, "radiation": self._radiation}
        self.booked_rows = tuple(FLOW_EFFECTS.index(name) for name, term in terms.items() if term is not None)
        self.booked_rows_with_laser = self.booked_rows + (FLOW_EFFECTS.index("laser"),)

    def _monotone_limit(self, diagonal):
        active = diagonal > 0
        if not np.any(active):
            return np.inf
        return float(np.min(self.heat_capacity_j_k[active] / diagonal[active]))


def padded_rows(matrix, count):
    """A CSR matrix as equal-width rows (ELL), stored slot by slot: ``(column, value)``
    arrays ``(W, N)``, W the longest row, entry ``[k, i]`` row i's k-th entry; shorter
    rows are padded with their own index and weight 0. Slot by slot, one member's pass
    runs W independent multiply-adds down the rows (5.5 µs for the paper's bed, against
    7.5 µs row by row, where each row's sum is one chain)."""
    if matrix is None or matrix.nnz == 0:
        return np.arange(count, dtype=np.uint32)[None, :], np.zeros((1, count))
    lengths = np.diff(matrix.indptr)
    width = int(lengths.max())
    rows = np.repeat(np.arange(count), lengths)
    slot = np.arange(matrix.nnz) - np.repeat(matrix.indptr[:-1], lengths)
    # unsigned: an index that cannot be negative spares the kernels numba's wraparound test
    column = np.repeat(np.arange(count, dtype=np.uint32)[None, :], width, axis=0)
    value = np.zeros((width, count))
    column[slot, rows] = matrix.indices
    value[slot, rows] = matrix.data
    return column, value


def _index_of(mask):
    """Indices where ``mask`` holds, or a whole-array slice when it holds everywhere
    (a slice is a view: the paper's all-surface monolayer then pays no gather)."""
    mask = np.asarray(mask, dtype=bool)
    return slice(None) if mask.all() else np.flatnonzero(mask)
