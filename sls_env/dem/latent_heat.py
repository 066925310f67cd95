"""Latent heat of melting, applied as an enthalpy correction after each temperature advance.

The integrators advance temperatures with the sensible heat capacity C_i = m_i c_p. A PA12
particle also takes up heat to melt its crystals over the DSC melting peak. Its enthalpy,
in J, is

    H_i = C_i T_i + m_i L f_i,

with L the latent heat (J/kg) and f_i ∈ [0, 1] its melted fraction. Heated along the
melting curve, f_i = F(T_i), F the cumulative melting curve: here the normalised integral
of a Gaussian DSC peak of centre T_p and standard deviation w, truncated to [T_on, T_end],

    F(T) = (Φ((T − T_p)/w) − Φ((T_on − T_p)/w)) / (Φ((T_end − T_p)/w) − Φ((T_on − T_p)/w)),

F = 0 below T_on and 1 above T_end (Φ the standard normal distribution). dH/dT = C_i +
m_i L F'(T) is then the apparent heat capacity a DSC scan measures. The engine evaluates F
through a cubic Hermite table of its values and slopes at 2048 equal intervals of the
range (within 1e-12 of the closed form): a look-up and a cubic instead of an erfc and an
exp.

After an advance has taken T_old to T_raw with the sensible C_i, the heat it put into the
particle, ΔH = C_i (T_raw − T_old), is read as an enthalpy change, and the new state is
the one of enthalpy H_old + ΔH:

    T + λ f = T_raw + λ f_old,   f = max(f_old, F(T)),   λ = m_i L / C_i = L / c_p (K),

the same λ for every particle (≈ 58.8 K for PA12: the temperature the whole melt's heat
would raise the solid by).

Its left side grows strictly with T, so the root is unique. Each particle also keeps its
melt front θ_i, the temperature on the melting curve its melt has reached (F(θ_i) = f_i):
a particle no hotter than θ_i heats sensibly, and for one beyond it the root lies in
[θ_i, T_raw]. :func:`settle_melting` takes it from a table of T against Ψ = T + λF(T),
finished by one Newton step (a bracketed Newton iteration where that step is not small),
then sets f from it and T from the equation itself, so that C_i T + m_i L f is conserved
to round-off whatever the root's error. The correction only ever moves T from T_raw
towards T_old (a particle that melts heats less), never past it.

Melting is one-way: f never decreases. PA12 melt recrystallises only once undercooled
well below its melting range, near 150 °C in a DSC cooling scan, and at 160–168 °C,
inside the sintering window, slowly enough for DSC to follow it isothermally (Zhao, Wudy
& Drummer 2018, "Crystallization Kinetics of Polyamide 12 during Selective Laser
Sintering", Polymers 10(2) 168, model that range): seconds and more, against the engine's
exposures of 10–100 ms. SLS holds the bed near 170 °C so that molten tracks stay molten
while the build goes on. A particle heated through the peak therefore keeps its latent
heat over an episode, and one that cools loses only sensible heat. A scene held below
≈ 150 °C for seconds lies outside this model (its melt would crystallise and give the
heat back).

The heat flows of an advance are computed at its sensible temperatures (operator
splitting): the correction is exact in energy, and exact in temperature where those flows
do not depend on temperature (a particle under the beam alone); where they do, the path of
a particle melting within an advance is first order in the advance's length.

**Melt heat capacity (an option).** DSC puts PA12's melt at a higher specific heat than
its solid (about 2.3 against 1.7 kJ/(kg·K); sources in :mod:`.pa2200`). With ``melt_specific_heat_j_kgk`` c_m set, a
particle's heat capacity follows the mixture rule c = (1 − f)·c_s + f·c_m through its
melted fraction, c_s the material's (the integrator's) specific heat. Its enthalpy is then

    H_i = m_i [c_s T_i + f_i (L + (c_m − c_s)(T_i − T_p))],

so that ∂H/∂T at fixed f is m_i c and ∂H/∂f is m_i L(T), the latent heat at T by
Kirchhoff's rule: L is the melt's enthalpy over the solid's at the DSC peak T_p. Along the
melting curve dH/dT = m_i [c + F'(T)·L(T)], the apparent heat capacity of a DSC scan
measured against a sigmoidal baseline. Each particle keeps e_i = H_i/C_i − T_i (K), and the
correction solves, with κ = c_m/c_s − 1,

    T + f (λ + κ (T − T_p)) = T_raw + e_old,   f = max(f_old, F(T)),

then sets e from that same equation (e = T_raw + e_old − T), so that Σ C_i (T_i + e_i) is
conserved to round-off whatever the root's error. A particle that melts no further (below
its melt front, cooling, or molten) has the closed form T = T_old + (T_raw − T_old)/(1 + κ f):
the melt heats and cools at c, not c_s. The left side grows strictly with T while c_m > 0
and L(T) > 0 over the melting range, so the root is again unique and bracketed by the
melt front and the temperature at fixed f. On the melting curve the left side is
G(T) = T + F(T)(λ + κ(T − T_p)), a function of T alone, so the root is found as
:func:`settle_melting` finds it: a table of T against G, one Newton step, and the bracketed
iteration where that step is not small. The default (c_m unset) is the model above,
whose kernel is left as it is.
"""

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from scipy.special import ndtr

from .units import celsius_to_kelvin
from .validation import require_positive

TABLE_INTERVALS = 2048
"""Equal intervals of the melting range on which F is tabulated: the cubic Hermite error,
h⁴·max|F⁗|/384, is below 1e-12 for PA12's 23 K range."""

INVERSE_INTERVALS = 4096
"""Equal steps of Ψ = T + λF(T) over [T_on, T_end + λ] at which the correction tabulates
the temperature for its first guess (≈ 0.02 K for PA12, close enough for one Newton step
to finish the root)."""

POLISH_LIMIT_K = 1e-6
"""Largest Newton step, K, from the table's guess that the correction takes as the last:
the error it leaves is ≈ |λF''|/2 · step² ≲ 1.5/K · step², below 1e-11 K."""

NEWTON_TOLERANCE_K = 1e-10
"""Newton step, K, below which the root's iteration stops (the error left is far smaller:
the last steps converge quadratically)."""

MAX_ITERATIONS = 100
"""Bisection alone halves a bracket of at most λ = L/c_p ≈ 60 K to 1e-10 K in 40 steps;
Newton from a bracket's middle takes five to ten."""


@dataclass(frozen=True)
class LatentHeat:
    """The melting of the particle material, as its DSC scan shows it.

    - ``latent_heat_j_kg``: L, the melting enthalpy, J/kg.
    - ``onset_k``: T_on, K, below which nothing melts.
    - ``peak_k``: T_p, K, the temperature of the DSC peak (the Gaussian's centre).
    - ``width_k``: w, K, the Gaussian's standard deviation (its full width at half
      maximum is 2.355 w).
    - ``end_k``: T_end, K, above which everything has melted.
    - ``source``: where these values come from.
    - ``melt_specific_heat_j_kgk``: c_m, J/(kg·K), the melt's specific heat; None (the
      default) heats the melt with the solid's c_p, as the model without it.
    """

    latent_heat_j_kg: float
    onset_k: float
    peak_k: float
    width_k: float
    end_k: float
    source: str = ""
    melt_specific_heat_j_kgk: float | None = None

    def __post_init__(self):
        require_positive("latent_heat_j_kg", self.latent_heat_j_kg, "J/kg")
        require_positive("onset_k", self.onset_k, "K")
        require_positive("peak_k", self.peak_k, "K")
        require_positive("width_k", self.width_k, "K")
        require_positive("end_k", self.end_k, "K")
        if not self.onset_k < self.peak_k < self.end_k:
            raise ValueError(
                f"the melting range must have onset_k < peak_k < end_k, got onset_k={self.onset_k!r}, "
                f"peak_k={self.peak_k!r}, end_k={self.end_k!r} K"
            )
        if self.melt_specific_heat_j_kgk is not None:
            require_positive("melt_specific_heat_j_kgk", self.melt_specific_heat_j_kgk, "J/(kg·K)")
        if not isinstance(self.source, str):
            raise ValueError(
                f"latent heat source must be a string naming where the values come from, got {self.source!r}"
            )

    def closed_form_melted_fraction(self, temperature_k):
        """F(T) from Φ itself (scipy's ndtr), dimensionless: what the table interpolates."""
        temperature = np.asarray(temperature_k, dtype=float)
        low, high = ndtr((np.array([self.onset_k, self.end_k]) - self.peak_k) / self.width_k)
        inside = (ndtr((temperature - self.peak_k) / self.width_k) - low) / (high - low)
        return np.where(temperature <= self.onset_k, 0.0, np.where(temperature >= self.end_k, 1.0, inside))

    def closed_form_melting_rate_per_k(self, temperature_k):
        """F'(T), 1/K: the truncated Gaussian density itself."""
        temperature = np.asarray(temperature_k, dtype=float)
        low, high = ndtr((np.array([self.onset_k, self.end_k]) - self.peak_k) / self.width_k)
        z = (temperature - self.peak_k) / self.width_k
        density = np.exp(-0.5 * z * z) / (math.sqrt(2.0 * math.pi) * self.width_k * (high - low))
        return np.where((temperature > self.onset_k) & (temperature < self.end_k), density, 0.0)

    @cached_property
    def curve(self):
        """The melting curve as the compiled functions take it: (T_on, T_end, intervals per
        K, F at the nodes, F' times the node spacing at the nodes), nodes at T_on +
        k(T_end − T_on)/n for k = 0…n."""
        nodes = np.linspace(self.onset_k, self.end_k, TABLE_INTERVALS + 1)
        values = self.closed_form_melted_fraction(nodes)
        values[0], values[-1] = 0.0, 1.0
        spacing = (self.end_k - self.onset_k) / TABLE_INTERVALS
        # the end nodes take the density just inside the range (one-sided slopes)
        inside = np.clip(nodes, np.nextafter(self.onset_k, np.inf), np.nextafter(self.end_k, -np.inf))
        slopes = self.closed_form_melting_rate_per_k(inside) * spacing
        return (float(self.onset_k), float(self.end_k), 1.0 / spacing,
                np.ascontiguousarray(values), np.ascontiguousarray(slopes))

    def melted_fraction(self, temperature_k):
        """F(T), dimensionless, of an array of temperatures in K (same shape), as the
        correction evaluates it."""
        return _evaluate(_melted_fraction_array, temperature_k, self.curve)

    def melting_rate_per_k(self, temperature_k):
        """F'(T), 1/K (the normalised DSC peak): the slope of :meth:`melted_fraction`."""
        return _evaluate(_melting_rate_array, temperature_k, self.curve)

    def apparent_specific_heat_j_kgk(self, temperature_k, specific_heat_j_kgk):
        """c_p + L F'(T), J/(kg·K): the heat capacity a DSC scan at these temperatures reads;
        with a melt specific heat, (1 − F) c_s + F c_m + F'(T) L(T)."""
        if self.melt_specific_heat_j_kgk is None:
            return specific_heat_j_kgk + self.latent_heat_j_kg * self.melting_rate_per_k(temperature_k)
        temperature = np.asarray(temperature_k, dtype=float)
        melted = self.melted_fraction(temperature)
        return ((1.0 - melted) * specific_heat_j_kgk + melted * self.melt_specific_heat_j_kgk
                + self.melting_rate_per_k(temperature) * self.latent_heat_at_j_kg(temperature, specific_heat_j_kgk))

    def latent_heat_at_j_kg(self, temperature_k, specific_heat_j_kgk):
        """L(T) = L + (c_m − c_s)(T − T_p), J/kg: the melt's enthalpy over the solid's at T
        (L itself without a melt specific heat)."""
        temperature = np.asarray(temperature_k, dtype=float)
        if self.melt_specific_heat_j_kgk is None:
            return np.full_like(temperature, self.latent_heat_j_kg)
        excess = self.melt_specific_heat_j_kgk - specific_heat_j_kgk
        return self.latent_heat_j_kg + excess * (temperature - self.peak_k)

    def specific_enthalpy_j_kg(self, temperature_k, specific_heat_j_kgk):
        """c_p T + L F(T), J/kg: the enthalpy along the melting curve (sensible part
        counted from 0 K, as the engine's stored heat Σ C_i T_i is); with a melt specific
        heat, c_s T + F(T) L(T)."""
        temperature = np.asarray(temperature_k, dtype=float)
        if self.melt_specific_heat_j_kgk is None:
            return specific_heat_j_kgk * temperature + self.latent_heat_j_kg * self.melted_fraction(temperature)
        return (specific_heat_j_kgk * temperature
                + self.melted_fraction(temperature) * self.latent_heat_at_j_kg(temperature, specific_heat_j_kgk))


PA12_MELTING = LatentHeat(
    latent_heat_j_kg=100e3,
    onset_k=float(celsius_to_kelvin(175.0)),
    peak_k=float(celsius_to_kelvin(186.6)),
    width_k=2.7,
    end_k=float(celsius_to_kelvin(198.0)),
    source=(
        "peak and width: the Nylon 12 apparent heat capacity of the COMSOL PA12 SLS model "
        "(finalbossqc/SLS), a DSC-derived table that peaks at 23.9 kJ/(kg·K) at 186.6 °C with a full "
        "width at half maximum of ≈ 6.3 K (w = 6.3/2.355 ≈ 2.7 K) and is back at its melt baseline "
        "by ≈ 198 °C; onset: the melt ratio of the PA2200 model in HSSSimulations.jl (Leete), zero "
        "below 175 °C, from a step-scan DSC of PA2200; L: ≈ 100 J/g, the first-heating melting "
        "enthalpy of SLS PA12 powder (the COMSOL table's peak above a straight baseline from 171 to "
        "204 °C integrates to 141 J/g, an upper figure: that baseline, 4.1 kJ/(kg·K) before the "
        "peak, is over twice the 1.7 kJ/(kg·K) of solid PA12)"
    ),
)
"""PA12 (PA2200) powder melting: L = 100 kJ/kg over 175–198 °C, peak 186.6 °C, w = 2.7 K.
The apparent heat capacity then peaks at c_p + L/(w√(2π)) ≈ 16.5 kJ/(kg·K) at 186.6 °C."""


class MeltState:
    """The melted fraction f of every particle and batch member, ``(N, B)``, and the
    correction that keeps Σ C_i T_i + Σ m_i L f_i what the integrator's heat flows make
    it, for particles of heat capacity C_i = m_i c_p. ``fraction`` starts (and restarts
    at a reset) on the melting curve, F(T); ``front_k`` is the temperature on the melting
    curve a particle's melt has reached, F(front) = f, clipped to [T_on, T_end].
    ``lanes`` (:func:`~.melt_lanes.lanes_for`, or None: entry by entry) offers the kernel
    that settles this material in vector lanes, where there is one."""

    def __init__(self, latent_heat, masses_kg, specific_heat_j_kgk, temperature_k, lanes=None):
        self.latent_heat = latent_heat
        self.latent_j = np.ascontiguousarray(np.asarray(masses_kg, dtype=float) * latent_heat.latent_heat_j_kg)
        self.latent_over_specific_heat_k = float(latent_heat.latent_heat_j_kg / specific_heat_j_kgk)
        self._curve = latent_heat.curve
        self.front_k = np.ascontiguousarray(np.clip(temperature_k, latent_heat.onset_k, latent_heat.end_k))
        self.fraction = np.ascontiguousarray(latent_heat.melted_fraction(self.front_k))
        self.excess_k = None
        mixture = latent_heat.melt_specific_heat_j_kgk is not None
        if not mixture:
            self._inverse = enthalpy_inverse_table(self.latent_over_specific_heat_k, *self._curve)
        else:
            self._take_melt_heat_capacity(latent_heat, masses_kg, specific_heat_j_kgk, temperature_k)
        self._entry_by_entry = settle_melting_mixture if mixture else settle_melting
        found = None if lanes is None else lanes(mixture, self._table_arguments(), self.fraction.size)
        self._settle_kernel, self._lanes = (self._entry_by_entry, None) if found is None else found

    def _take_melt_heat_capacity(self, latent_heat, masses_kg, specific_heat_j_kgk, temperature_k):
        """The melt's own heat capacity: each particle keeps e = H/C − T (see the module
        docstring)."""
        self.capacity_j_k = np.ascontiguousarray(np.asarray(masses_kg, dtype=float) * specific_heat_j_kgk)
        self.capacity_excess = float(latent_heat.melt_specific_heat_j_kgk / specific_heat_j_kgk - 1.0)
        for edge_k in (latent_heat.onset_k, latent_heat.end_k):
            if not self.latent_over_specific_heat_k + self.capacity_excess * (edge_k - latent_heat.peak_k) > 0.0:
                raise ValueError(
                    f"the latent heat L + (c_m − c_s)(T − T_p) must stay positive over the melting range, but "
                    f"melt_specific_heat_j_kgk={latent_heat.melt_specific_heat_j_kgk!r} J/(kg·K) against the solid's "
                    f"{specific_heat_j_kgk!r} makes it negative at {edge_k!r} K")
        self.excess_k = np.ascontiguousarray(self._excess(self.fraction, np.asarray(temperature_k, dtype=float)))
        self._inverse = mixture_inverse_table(self.latent_over_specific_heat_k, self.capacity_excess,
                                              latent_heat.peak_k, *self._curve)

    def _excess(self, fraction, temperature_k):
        """e = f (λ + κ (T − T_p)), K: a particle's enthalpy over C beyond T."""
        return fraction * (self.latent_over_specific_heat_k
                           + self.capacity_excess * (temperature_k - self.latent_heat.peak_k))

    def settle(self, temperature_k):
        """Moves the temperatures an integrator has just advanced (``(N, B)``, or its first
        rows, in place) and the melted fractions to the state of the same enthalpy."""
        if self._lanes is not None and not temperature_k.flags.c_contiguous:
            # the lanes run over flat views; the plain entry-by-entry settle takes any
            # layout (the mixture's runs over flat views too, and refuses one, as before)
            self._entry_by_entry(temperature_k, *self._arrays(), *self._table_arguments())
            return
        self._settle_kernel(temperature_k, *self.settle_arguments()[1])

    def settle_arguments(self):
        """What :meth:`settle` passes its kernel after the temperatures, for a caller that
        settles inside a compiled call of its own: ``(kind, arguments)``, ``kind`` the
        kernel's: ``"plain"`` (:func:`settle_melting`), ``"mixture"``
        (:func:`settle_melting_mixture`, a melt specific heat), or ``"plain lanes"`` and
        ``"lanes"`` (:func:`~.melt_lanes.settle_plain_in_lanes` and
        :func:`~.melt_lanes.settle_in_lanes`, the same settles for PA12's melting, whose
        tables they have compiled in). The arrays are this state's own, settled in place."""
        if self._lanes is not None:
            return ("lanes" if self.excess_k is not None else "plain lanes"), self._arrays() + self._lanes
        return ("plain" if self.excess_k is None else "mixture"), self._arrays() + self._table_arguments()

    def _arrays(self):
        """The arrays a settle moves: fractions, fronts and (with a melt specific heat) excesses."""
        return (self.fraction, self.front_k) + (() if self.excess_k is None else (self.excess_k,))

    def _table_arguments(self):
        """What the entry-by-entry kernel takes after the state's arrays: λ, then (with a
        melt specific heat) κ and T_p, the melting curve's table and the inverse table."""
        mixture = () if self.excess_k is None else (self.capacity_excess, self.latent_heat.peak_k)
        return (self.latent_over_specific_heat_k, *mixture, *self._curve, *self._inverse)

    def reset(self, members, temperature_k):
        """Puts the masked batch members' fractions back on the melting curve of their
        (new) temperatures."""
        latent_heat = self.latent_heat
        self.front_k[:, members] = np.clip(temperature_k[:, members], latent_heat.onset_k, latent_heat.end_k)
        self.fraction[:, members] = latent_heat.melted_fraction(self.front_k[:, members])
        if self.excess_k is not None:
            self.excess_k[:, members] = self._excess(self.fraction[:, members], temperature_k[:, members])

    def stored_heat_j(self):
        """Σ m_i L f_i, J per batch member; with a melt specific heat, Σ C_i e_i, the
        latent heat and the melt's sensible heat beyond the solid's together."""
        if self.excess_k is None:
            return self.latent_j @ self.fraction
        return self.capacity_j_k @ self.excess_k

    def latent_heat_j(self):
        """Σ m_i L f_i, J per batch member: the part of :meth:`stored_heat_j` that is latent
        heat at the DSC peak; the rest (with a melt specific heat) is the melt's sensible
        heat beyond the solid's, Σ m_i (c_m − c_s) f_i (T_i − T_p)."""
        return self.latent_j @ self.fraction


def enthalpy_inverse_table(latent_k, onset_k, end_k, per_k, values, slopes):
    """The temperature on the melting curve as a function of Ψ = T + λF(T) (K; the
    enthalpy over C), tabulated for the correction's first guess: (Ψ at the first node,
    nodes per K of Ψ, T at the nodes, dT/dΨ times the node spacing at the nodes), nodes at
    equal steps of Ψ from Ψ(T_on) = T_on to Ψ(T_end) = T_end + λ, so that the kinks of F
    at the ends of the range fall on the table's ends."""
    levels = np.linspace(onset_k, end_k + latent_k, INVERSE_INTERVALS + 1)
    spacing = (end_k + latent_k - onset_k) / INVERSE_INTERVALS
    temperature = np.empty_like(levels)
    slope = np.empty_like(levels)
    _invert_levels(levels, latent_k, onset_k, end_k, per_k, values, slopes, temperature, slope)
    return float(onset_k), 1.0 / spacing, temperature, slope * spacing


def mixture_inverse_table(latent_k, excess, reference_k, onset_k, end_k, per_k, values, slopes):
    """:func:`enthalpy_inverse_table` for a melt specific heat: the temperature on the
    melting curve as a function of G = T + F(T)(λ + κ(T − T_p)) (K), nodes at equal steps
    of G from G(T_on) = T_on to G(T_end) = T_end + λ + κ(T_end − T_p). G depends on the
    material alone, not on the particle, so one table serves every entry, as Ψ's does."""
    top = end_k + latent_k + excess * (end_k - reference_k)
    levels = np.linspace(onset_k, top, INVERSE_INTERVALS + 1)
    spacing = (top - onset_k) / INVERSE_INTERVALS
    temperature = np.empty_like(levels)
    slope = np.empty_like(levels)
    _invert_mixture_levels(levels, latent_k, excess, reference_k, onset_k, end_k, per_k, values, slopes,
                           temperature, slope)
    return float(onset_k), 1.0 / spacing, temperature, slope * spacing


# ---------------------------------------------------------------------- compiled
@njit(cache=True, nogil=True)
def _interval(temperature_k, onset_k, per_k, intervals):
    """(interval, position in it ∈ [0, 1]) of a value inside a table's range."""
    position = (temperature_k - onset_k) * per_k
    node = min(max(int(position), 0), intervals - 1)
    return node, position - node


@njit(cache=True, nogil=True)
def _hermite(k, t, values, slopes):
    """The cubic Hermite interpolant of a table at position t ∈ [0, 1] of interval k."""
    t2 = t * t
    t3 = t2 * t
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * values[k] + (t3 - 2.0 * t2 + t) * slopes[k]
            + (3.0 * t2 - 2.0 * t3) * values[k + 1] + (t3 - t2) * slopes[k + 1])


@njit(cache=True, nogil=True)
def _melted_fraction(temperature_k, onset_k, end_k, per_k, values, slopes):
    """F(T) from the cubic Hermite table."""
    if temperature_k <= onset_k:
        return 0.0
    if temperature_k >= end_k:
        return 1.0
    k, t = _interval(temperature_k, onset_k, per_k, values.shape[0] - 1)
    return _hermite(k, t, values, slopes)


@njit(cache=True, nogil=True)
def _fraction_and_rate(temperature_k, onset_k, end_k, per_k, values, slopes):
    """(F(T), F'(T)) from one look-up of the table; F' is the derivative of the cubic.
    Selects, not branches (the look-up is clamped to the table, and outside the range its
    values are not taken), so that a loop over entries of compiled-in tables runs in
    vector lanes (:mod:`.melt_lanes`)."""
    k, t = _interval(temperature_k, onset_k, per_k, values.shape[0] - 1)
    t2 = t * t
    on_curve = _hermite(k, t, values, slopes)
    rate = per_k * ((6.0 * t2 - 6.0 * t) * (values[k] - values[k + 1]) + (3.0 * t2 - 4.0 * t + 1.0) * slopes[k]
                    + (3.0 * t2 - 2.0 * t) * slopes[k + 1])
    below, above = temperature_k <= onset_k, temperature_k >= end_k
    return 0.0 if below else (1.0 if above else on_curve), 0.0 if below | above else rate


@njit(cache=True, nogil=True)
def _melted_fraction_array(temperature_k, out, onset_k, end_k, per_k, values, slopes):
    for k in range(temperature_k.shape[0]):
        out[k] = _melted_fraction(temperature_k[k], onset_k, end_k, per_k, values, slopes)


@njit(cache=True, nogil=True)
def _melting_rate_array(temperature_k, out, onset_k, end_k, per_k, values, slopes):
    for k in range(temperature_k.shape[0]):
        out[k] = _fraction_and_rate(temperature_k[k], onset_k, end_k, per_k, values, slopes)[1]


def _evaluate(kernel, temperature_k, curve):
    temperature = np.asarray(temperature_k, dtype=float)
    flat = np.ascontiguousarray(temperature.ravel())
    out = np.empty_like(flat)
    kernel(flat, out, *curve)
    return out.reshape(temperature.shape)


@njit(cache=True, nogil=True)
def _enthalpy_root(level, low, high, start, latent_k, onset_k, end_k, per_k, values, slopes):
    """T ∈ [low, high] with Ψ(T) = T + λF(T) = level, given Ψ(low) ≤ level ≤ Ψ(high):
    Newton's method from ``start``, bisecting where a step would leave the bracket or fail
    to halve the step before last (it then cycles or crawls, as at the range's kinks)."""
    current = start
    last = before_last = high - low
    for _ in range(MAX_ITERATIONS):
        melted, rate = _fraction_and_rate(current, onset_k, end_k, per_k, values, slopes)
        residual = current + latent_k * melted - level
        if residual > 0.0:
            high = current
        elif residual < 0.0:
            low = current
        else:
            return current
        step = residual / (1.0 + latent_k * rate)
        if abs(step) <= NEWTON_TOLERANCE_K:
            # converged: take the last step before asking whether it stays inside, since it
            # may round onto the bracket's end
            return current - step
        following = current - step
        if not low < following < high or abs(step) > 0.5 * before_last:
            following = 0.5 * (low + high)
            step = current - following
        before_last, last = last, abs(step)
        current = following
    return current


@njit(cache=True, nogil=True)
def _invert_levels(levels, latent_k, onset_k, end_k, per_k, values, slopes, temperature, slope):
    inside_low = onset_k + 1e-9 / per_k
    inside_high = end_k - 1e-9 / per_k
    for j in range(levels.shape[0]):
        level = levels[j]
        low = max(onset_k, level - latent_k)
        high = min(end_k, level)
        found = _enthalpy_root(level, low, high, 0.5 * (low + high), latent_k, onset_k, end_k, per_k, values, slopes)
        temperature[j] = found
        # one-sided at the ends: the slope just inside the range
        rate = _fraction_and_rate(min(max(found, inside_low), inside_high), onset_k, end_k, per_k, values, slopes)[1]
        slope[j] = 1.0 / (1.0 + latent_k * rate)


@njit(cache=True, nogil=True)
def settle_melting(temperature_k, fraction, front_k, latent_k, onset_k, end_k, per_k, values, slopes,
                   level_low_k, level_per_k, level_temperature_k, level_slopes):
    """The enthalpy correction, in place on ``(N, B)`` temperatures (K), melted fractions
    and melt fronts: each entry solves T + λf = T_raw + λf_old with f = max(f_old, F(T)).

    A particle no hotter than its melt front (below the onset, cooling, or reheating what
    has melted before) or already molten is left as it is. One whose whole remaining melt
    fits below T_end takes the closed form T_raw − λ(1 − f_old). For the others the root
    of Ψ(T) = T + λF(T) = T_raw + λf_old lies in [max(front, T_raw − λ(1 − f_old)), T_raw];
    the inverse table's guess is polished by one Newton step, or, where that step is not
    already small (it never is, unless the tables are too coarse for the curve), by
    :func:`_enthalpy_root`."""
    rows, members = temperature_k.shape
    level_intervals = level_temperature_k.shape[0] - 1
    for i in range(rows):
        for b in range(members):
            raw = temperature_k[i, b]
            if not raw > onset_k:  # most of a bed: one load decides; a NaN passes on untouched
                continue
            front = front_k[i, b]
            if not raw > front or front >= end_k:
                continue
            old = fraction[i, b]
            all_melted = raw - latent_k * (1.0 - old)
            if all_melted >= end_k:
                temperature_k[i, b] = all_melted
                fraction[i, b] = 1.0
                front_k[i, b] = end_k
                continue
            level = raw + latent_k * old
            low = max(front, all_melted)
            k, t = _interval(level, level_low_k, level_per_k, level_intervals)
            current = min(max(_hermite(k, t, level_temperature_k, level_slopes), low), raw)
            melted, rate = _fraction_and_rate(current, onset_k, end_k, per_k, values, slopes)
            step = (current + latent_k * melted - level) / (1.0 + latent_k * rate)
            if abs(step) <= POLISH_LIMIT_K:
                # after this step the root is within ≈ |λF''|·step²/2 ≲ 1e-12 K
                current -= step
                melted -= rate * step
            else:
                current = _enthalpy_root(level, low, raw, current, latent_k, onset_k, end_k, per_k, values, slopes)
                melted = _melted_fraction(current, onset_k, end_k, per_k, values, slopes)
            if not melted > old:
                continue
            melted = min(melted, 1.0)
            # T from the enthalpy itself: C T + m L f is conserved whatever the root's error
            temperature_k[i, b] = raw - latent_k * (melted - old)
            fraction[i, b] = melted
            front_k[i, b] = current


@njit(cache=True, nogil=True)
def _mixture_root(level, low, high, latent_k, excess, reference_k, onset_k, end_k, per_k, values, slopes):
    """T ∈ [low, high] with T + F(T)(λ + κ(T − T_p)) = level, the left side below ``level``
    at ``low`` and not below it at ``high``: Newton's method from the bracket's middle,
    bisecting where a step would leave the bracket or fail to halve the step before last."""
    current = 0.5 * (low + high)
    last = before_last = high - low
    for _ in range(MAX_ITERATIONS):
        melted, rate = _fraction_and_rate(current, onset_k, end_k, per_k, values, slopes)
        latent = latent_k + excess * (current - reference_k)
        residual = current + melted * latent - level
        if residual > 0.0:
            high = current
        elif residual < 0.0:
            low = current
        else:
            return current
        step = residual / (1.0 + rate * latent + excess * melted)
        if abs(step) <= NEWTON_TOLERANCE_K:
            return current - step
        following = current - step
        if not low < following < high or abs(step) > 0.5 * before_last:
            following = 0.5 * (low + high)
            step = current - following
        before_last, last = last, abs(step)
        current = following
    return current


@njit(cache=True, nogil=True)
def _invert_mixture_levels(levels, latent_k, excess, reference_k, onset_k, end_k, per_k, values, slopes,
                           temperature, slope):
    inside_low = onset_k + 1e-9 / per_k
    inside_high = end_k - 1e-9 / per_k
    for j in range(levels.shape[0]):
        level = levels[j]
        # G(T) ≥ T, and G(T) ≤ T + λ + κ(T − T_p) while that latent heat is positive
        low = max(onset_k, (level - latent_k + excess * reference_k) / (1.0 + excess))
        high = min(end_k, level)
        found = _mixture_root(level, low, high, latent_k, excess, reference_k, onset_k, end_k, per_k, values,
                              slopes)
        temperature[j] = found
        inside = min(max(found, inside_low), inside_high)
        melted, rate = _fraction_and_rate(inside, onset_k, end_k, per_k, values, slopes)
        slope[j] = 1.0 / (1.0 + rate * (latent_k + excess * (inside - reference_k)) + excess * melted)


@njit(cache=True, nogil=True)
def settle_melting_mixture(temperature_k, fraction, front_k, excess_k, latent_k, excess, reference_k, onset_k,
                           end_k, per_k, values, slopes, level_low_k, level_per_k, level_temperature_k,
                           level_slopes):
    """The enthalpy correction with a melt specific heat, in place on ``(N, B)``
    temperatures (K), melted fractions, melt fronts and enthalpy excesses e = H/C − T (K):
    each entry solves T + f(λ + κ(T − T_p)) = T_raw + e_old with f = max(f_old, F(T)) and
    sets e = T_raw + e_old − T. A solid particle below the onset is left as it is.

    A particle that melts further has its root on the melting curve, where the equation
    is G(T) = T + F(T)(λ + κ(T − T_p)) = T_raw + e_old whatever the particle: the inverse
    table of G (:func:`mixture_inverse_table`) gives the guess, one Newton step polishes
    it, and :func:`_mixture_root` takes over where that step is not small.

    Most entries of a bed under a beam settle at the melted fraction they hold, below
    their melt front: a first pass settles those in plain selects over the flat ``(N·B,)``
    views (:func:`_settle_at_held_fraction`, in vector lanes) and marks the rest, which a
    second pass solves one by one; the same arithmetic as entry by entry (for PA 2200,
    :func:`~.melt_lanes.settle_in_lanes` runs that second pass in vector lanes). The second
    pass is written out here, not in a helper: numba's inlining of a helper that takes
    the arrays counts each of them in and out of its references at every call, which cost
    more than the solve (tried: 3.5× slower)."""
    temperature, held_fraction = temperature_k.reshape(-1), fraction.reshape(-1)
    fronts, excesses = front_k.reshape(-1), excess_k.reshape(-1)
    melting = np.empty(temperature.shape[0], dtype=np.bool_)
    _settle_at_held_fraction(temperature, held_fraction, fronts, excesses, latent_k - excess * reference_k, excess,
                             onset_k, end_k, melting)
    level_intervals = level_temperature_k.shape[0] - 1
    for k in range(temperature.shape[0]):
        if not melting[k]:
            continue
        old = held_fraction[k]
        level = temperature[k] + excesses[k]
        held = (level - old * (latent_k - excess * reference_k)) / (1.0 + excess * old)
        front = fronts[k]
        all_melted = mixture_all_melted_k(level, latent_k, excess, reference_k)
        if all_melted >= end_k:
            temperature[k], held_fraction[k], fronts[k], excesses[k] = melted_through_outcome(level, all_melted, end_k)
            continue
        high = min(held, end_k)
        interval, t = _interval(level, level_low_k, level_per_k, level_intervals)
        current = min(max(_hermite(interval, t, level_temperature_k, level_slopes), front), high)
        melted, rate = _fraction_and_rate(current, onset_k, end_k, per_k, values, slopes)
        latent = latent_k + excess * (current - reference_k)
        step = (current + melted * latent - level) / (1.0 + rate * latent + excess * melted)
        if abs(step) <= POLISH_LIMIT_K:
            # the root is then within ≈ |G''/G'|·step²/2 ≲ 1e-12 K of this step's end
            current -= step
            melted -= rate * step
        else:
            current = _mixture_root(level, front, high, latent_k, excess, reference_k, onset_k, end_k, per_k, values,
                                    slopes)
            melted = _melted_fraction(current, onset_k, end_k, per_k, values, slopes)
        temperature[k], held_fraction[k], fronts[k], excesses[k] = mixture_outcome(level, old, held, front, current,
                                                                                  melted)


@njit(cache=True, nogil=True, inline="always")
def mixture_all_melted_k(level, latent_k, excess, reference_k):
    """The temperature (K) of a mixture entry of enthalpy ``level`` (T_raw + e_old, K) were
    all of it melted: its latent heat ``latent_k`` (K, at ``reference_k``) paid, with the
    melt's specific heat ``excess`` (relative) above the solid's."""
    return (level - latent_k + excess * reference_k) / (1.0 + excess)


@njit(cache=True, nogil=True, inline="always")
def melted_through_outcome(level, all_melted, end_k):
    """(T, f, front, e) of a mixture entry of enthalpy ``level`` that melts through in one
    advance: at its all-melted temperature (:func:`mixture_all_melted_k`, at or above the
    melt's end ``end_k``), wholly molten, its front at the end."""
    return all_melted, 1.0, end_k, level - all_melted


@njit(cache=True, nogil=True, inline="always")
def mixture_outcome(level, old, held, front, root, melted):
    """(T, f, front, e) of an entry of enthalpy ``level`` (T_raw + e_old, K) that held the
    fraction ``old``, given its root on the melting curve and the share melted there: at
    the root where that share is more than it held, else at ``held``, the temperature of
    its enthalpy at the fraction it holds. Scalars in and out, so that a kernel's loop
    calls it at no cost (a helper taking the arrays would count each of them in and out
    of its references at every call)."""
    melted = min(melted, 1.0)
    if not melted > old:
        return held, old, front, level - held
    return root, melted, root, level - root


@njit(cache=True, nogil=True, error_model="numpy")
def _settle_at_held_fraction(temperature, fraction, front_k, excess_k, held_latent_k, excess, onset_k, end_k,
                             melting):
    """:func:`settle_melting_mixture`'s first pass: each flat entry that is molten or above
    the onset and whose enthalpy at the fraction it holds lies at or below its melt front
    (or whose front has reached the end of the melt) settles there; ``melting`` marks
    those that melt further. Plain selects (``|`` and ``&``, not "or" and "and", whose
    branches would keep the loop scalar) under numpy's error model (numba's default would
    test each division for a zero divisor, another branch); a NaN passes on untouched or
    settles at its held fraction, as entry by entry."""
    for k in range(temperature.shape[0]):
        raw, old, held_excess, front = temperature[k], fraction[k], excess_k[k], front_k[k]
        level = raw + held_excess
        # the temperature of this enthalpy at the melted fraction held
        held = (level - old * held_latent_k) / (1.0 + excess * old)
        settles = (old != 0.0) | (raw > onset_k)  # else solid below the onset
        on_held = (not held > front) | (front >= end_k)
        at_held = settles & on_held
        temperature[k] = held if at_held else raw
        excess_k[k] = level - held if at_held else held_excess
        melting[k] = settles & (not on_held)
