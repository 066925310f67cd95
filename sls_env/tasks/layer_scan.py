"""LayerScan: a hatch of one layer of the physical scene at machine speeds.

The beam scans the process-scale PA12 bed (:func:`~sls_env.dem.physical.physical_scene`)
at 2 m/s, and the controller sets its power every 0.1 ms, the time the beam takes to
move one beam radius. The targets are the fresh layer's particles under the lit beam
(:data:`FRESH_LAYER_M`, 0.12 mm below the bed's local surface). A target counts as
consolidated once it has melted through (its
temperature has passed the end of PA12's DSC peak, 198 °C, so its whole latent heat is
in): molten powder then densifies over the seconds the bed is held hot, which an episode
of milliseconds does not simulate (consolidation reaches C ≈ 0.5 after about 8 s at
200 °C). Every particle above 300 °C counts as degraded.
"""

import numpy as np

from ..dem.beam_share import highest_absorption_scale
from ..dem.beds import PA12_MEDIAN_DIAMETER_M
from ..dem.geometry import depth_below_surface_m
from ..dem.latent_heat import PA12_MELTING
from ..dem.material import PA12
from ..dem.physical import (
    PHYSICAL_BEAM_RADIUS_M,
    PHYSICAL_HATCH_SPACING_M,
    PHYSICAL_POWER_W,
    PHYSICAL_PREHEAT_C,
    PHYSICAL_SCAN_SPEED_M_S,
    first_release_scene,
    physical_scene,
)
from ..dem.process_bed import process_bed_box
from ..dem.units import kelvin_to_celsius
from ..dem.validation import require_flag
from . import randomization
from .hatch import LASER_FEATURE, MACHINE_SCANNER, PATH_FEATURES
from .reward import LAYER_SCAN_SEVERITY_SCALE_K_S, SINTERING_WINDOW_C
from .scan_track import MACHINE_VERSION_REWARD_WEIGHTS, ScanTrackTask

LAYER_SCANNER_TOP_SPEED_M_S = 5.0
"""The fastest this task's scanner marks, m/s: the bound of every drawn top speed and
the scale of the observed speed."""

LAYER_COOLDOWN_S = 1e-3
"""Time the episode runs on after the path ends, s: the last vector's particles peak
within a fraction of a millisecond of the beam leaving them."""

LAYER_CAMERA_HALF_WIDTH_M = 0.6e-3
"""The machine sensors' image spans ±0.6 mm around the beam: the widest preset hatch
spacing (0.32 mm, hard test) and the beam radius (0.2 mm) put the previous vector's
trace within ±0.52 mm; the rest is a margin of about a pixel beyond its far edge."""

LAYER_BED_MARGIN_M = 60e-6
"""Least distance between the lit beam's edge and the bed's edge, m (one median particle)."""

LAYER_SUBSTEP_TRAVEL_M = 0.5 * PA12_MEDIAN_DIAMETER_M
"""The farthest the beam moves in one beam substep, m: one median particle radius."""

FRESH_LAYER_M = 0.12e-3
"""Thickness of the layer a hatch builds, m: a target's centre lies at most this far below
the bed's local surface. SLS machines spread PA12 in layers of 0.1–0.15 mm; 0.12 mm is
EOS's standard PA 2200 setting (EOS PA 2200 material data sheet). The powder below it is
the earlier layers' and the substrate, which the beam heats but need not melt."""

FRESH_LAYER_SURFACE_REACH_M = PA12_MEDIAN_DIAMETER_M
"""How far in plan a particle looks for the highest sphere top above it, m (one median
particle): the local surface its depth is measured from
(:func:`~sls_env.dem.geometry.depth_below_surface_m`)."""

MELTED_THROUGH_C = float(kelvin_to_celsius(PA12_MELTING.end_k))
"""A target is consolidated once it reaches this, °C: the end of the DSC peak (198 °C),
above which the latent-heat model holds it fully molten."""

LAYER_PATH = {"line_count": 3, "line_length_m": 2.0e-3, "hatch_spacing_m": PHYSICAL_HATCH_SPACING_M,
              "orientation_deg": 0.0, "raster": 0, "reverse": 0, "top_speed_m_s": PHYSICAL_SCAN_SPEED_M_S}
"""The fixed hatch: three 2 mm vectors 0.25 mm apart across the bed's middle, scanned
as a serpentine at up to 2 m/s."""

LAYER_PATH_PRESETS = {
    ("medium", "train"): {"line_length_m": (1.6e-3, 2.0e-3), "reverse": (0, 1), "top_speed_m_s": (1.5, 2.5)},
    ("medium", "test"): {"line_length_m": (1.4e-3, 2.2e-3), "reverse": (0, 1), "top_speed_m_s": (1.4, 2.8)},
    ("hard", "train"): {"line_count": (2, 3), "line_length_m": (1.2e-3, 2.0e-3), "orientation_deg": (-4.0, 4.0),
                        "hatch_spacing_m": (200e-6, 300e-6), "raster": (0, 1), "reverse": (0, 1),
                        "top_speed_m_s": (1.0, 3.0)},
    ("hard", "test"): {"line_count": (2, 3), "line_length_m": (1.0e-3, 2.2e-3), "orientation_deg": (-6.0, 6.0),
                       "hatch_spacing_m": (180e-6, 320e-6), "raster": (0, 1), "reverse": (0, 1),
                       "top_speed_m_s": (0.8, 3.5)},
}
"""Harder levels draw the hatch and the speed (1–3 m/s in training, 0.8–3.5 m/s in test)."""


class LayerScanTask(ScanTrackTask):
    """A hatch of scan vectors over the physical PA12 bed at machine speeds (see the
    module docstring): by default three 2 mm vectors 0.25 mm apart, a serpentine at up
    to 2 m/s under a 0.4 mm beam of up to 30 W, power set every 0.1 ms. The episode
    ends, terminally, 1 ms after the path does."""

    name = "LayerScan"
    default_control_dt_s = PHYSICAL_BEAM_RADIUS_M / PHYSICAL_SCAN_SPEED_M_S
    default_max_power_w = 2.0 * PHYSICAL_POWER_W
    default_preheat_c = PHYSICAL_PREHEAT_C
    beam_radius_m = PHYSICAL_BEAM_RADIUS_M
    sintering_window_c = (MELTED_THROUGH_C, SINTERING_WINDOW_C[1])
    nominal_path = LAYER_PATH
    path_presets = LAYER_PATH_PRESETS
    bed_size_m = tuple(process_bed_box().size_m[:2])
    bed_margin_m = LAYER_BED_MARGIN_M
    scanner = MACHINE_SCANNER
    scanner_top_speed_m_s = LAYER_SCANNER_TOP_SPEED_M_S
    substep_travel_m = LAYER_SUBSTEP_TRAVEL_M
    cooldown_s = LAYER_COOLDOWN_S
    camera_half_width_m = LAYER_CAMERA_HALF_WIDTH_M
    severity_scale_k_s = LAYER_SCAN_SEVERITY_SCALE_K_S
    max_absorption_scale = highest_absorption_scale(PA12.absorptance)  # the physical scene's measured A

    def ranges(self, difficulty=randomization.DEFAULT_DIFFICULTY, split="train"):
        """ScanTrack's ranges, with ``absorption_scale`` capped at 1/A: on this scene it
        multiplies the bed's absorptance A = 0.95 (every absorbed share, the substrate's
        too), and the absorbed light cannot exceed the delivered."""
        ranges = super().ranges(difficulty, split)
        low, high = ranges["absorption_scale"]
        cap = self.max_absorption_scale
        ranges["absorption_scale"] = (min(low, cap), min(high, cap))
        return ranges

    def targetable(self, particles):
        """The fresh layer: particles whose centres lie within :data:`FRESH_LAYER_M` of the
        bed's local surface. The deeper powder shows through gaps between the top
        particles, so the beam reaches some of it, but it is not the layer being built."""
        depth = depth_below_surface_m(particles.positions_m, particles.radii_m, FRESH_LAYER_SURFACE_REACH_M)
        return depth <= FRESH_LAYER_M

    def build_scene(self, preheat_c):
        first = self.path(self.nominal_path).waypoints_m[0]
        return first_release_scene(power_w=0.0, preheat_c=preheat_c, beam_center_m=tuple(first))


class MachineLayerScanTask(LayerScanTask):
    """LayerScan as a machine's scanner controller runs it (LayerScan-v1): the beam moves
    between vectors in laser-off jumps, and with ``skywriting`` (the default, as SLS
    machines' controllers run their hatches) brakes and accelerates outside the part,
    laser off, so that it crosses every vector at its marking speed. Without sky writing
    the beam brakes to the corner speed at every vector end with the laser on: that
    turnaround is the controller's to compensate, by its power along the vector. The
    targets are the fresh layer's particles under the lit vectors; the observation adds
    :data:`~.hatch.LASER_FEATURE`, the share of the coming control step that is lit."""

    gated_links = True
    path_features = PATH_FEATURES + (LASER_FEATURE,)
    deprecated_damage_key = False

    def __init__(self, skywriting=True, sensors="patch", bed_path=None):
        """``bed_path``: an .npz of ``python -m sls_env.dem.process_bed --seed S``, another
        packing of the shipped bed's recipe to scan (None: the shipped bed). The hatch is
        laid out and fitted on the shipped bed's area whatever the packing, so that an
        episode's draws (its path, and the noise drawn after it) are the same on every
        bed; a packing's own area may differ from it by less than
        :data:`LAYER_BED_MARGIN_M` a side, which keeps every hatch on the bed."""
        super().__init__(sensors)
        self.skywriting = require_flag("skywriting", skywriting)
        self.bed_path = bed_path
        if bed_path is not None:
            size = np.asarray(process_bed_box(bed_path).size_m[:2])
            if np.any(np.abs(size - np.asarray(self.bed_size_m)) >= LAYER_BED_MARGIN_M):
                raise ValueError(f"bed_path {str(bed_path)!r} is a bed of {size[0] * 1e3:.3f} × {size[1] * 1e3:.3f} "
                                 f"mm, where LayerScan's hatches are laid out on the shipped bed's "
                                 f"{self.bed_size_m[0] * 1e3:.3f} × {self.bed_size_m[1] * 1e3:.3f} mm: a packing of "
                                 f"its recipe, within {LAYER_BED_MARGIN_M * 1e6:.0f} µm of it a side, is allowed")

    def build_scene(self, preheat_c):
        """The physical scene as it now stands (:func:`~sls_env.dem.physical.physical_scene`'s
        defaults): PA 2200's records, the bulk density measured in the machine, and optics
        that realise their declared depth below the bed's mean surface; on
        :attr:`bed_path`'s packing where one is given."""
        first = self.path(self.nominal_path).waypoints_m[0]
        return physical_scene(power_w=0.0, preheat_c=preheat_c, beam_center_m=tuple(first), bed_path=self.bed_path)


class MachineSensorLayerScanTask(MachineLayerScanTask):
    """LayerScan observed by a machine's sensors (LayerScan-v2, :mod:`.machine_sensors`),
    its reward charging the damage's severity
    (:data:`~.scan_track.MACHINE_VERSION_REWARD_WEIGHTS`), and its cool-down running until
    no particle can still pass 300 °C ("damage"), at most 20 ms. v1's fixed 1 ms ended
    the nominal hatch at 15 W with its hottest particle still at 322 °C; run until
    settled, that episode's cool-down takes 9 ms (90 control steps after a 47-step
    path), at 12 W none, and at 18 W the whole cap (hottest still at 300 °C). The
    window's lower edge is not waited for: a 172 °C bed takes longer than the cap to fall
    below 198 °C, so that every episode would run to it."""

    default_reward_weights = MACHINE_VERSION_REWARD_WEIGHTS
    settle_cooldown = "damage"

    def __init__(self, skywriting=True, sensors="machine", bed_path=None):
        super().__init__(skywriting, sensors, bed_path)
