"""ScanTrack: a beam on a serpentine hatch, where heat builds up at turnarounds and on
later lines, so that no constant power keeps every scanned particle in the window."""

import numpy as np

from ..dem.beds import PAPER_PARTICLE_RADIUS_M
from ..dem.memo import ArrayMemo
from ..dem.paper import paper_scene

SCAN_SPEED_M_S = 0.1
"""Top beam speed along a line, m/s (slow for SLS, whose scanners run at 1–10 m/s, so that
one control step moves the beam about two particle diameters)."""

CORNER_SPEED_M_S = 0.01
"""Beam speed at each corner of the hatch, m/s: a galvanometer scanner must brake to turn."""

SCANNER_ACCELERATION_M_S2 = 10.0
"""Braking and acceleration of the beam near corners, m/s²; with the speeds above the
beam ramps over ≈ 0.5 mm at each end of a line, where it deposits up to 10× the energy
per length: the turnaround heat build-up of real hatches."""

SCAN_PREHEAT_C = 150.0
"""Default bed temperature, °C: cooler than the paper's 170 °C, so that sintering takes a
real dose (+30 K) and the window's headroom (+150 K) can be exhausted at the corners."""

HATCH_SPACING_M = 200e-6
"""Distance between neighbouring scan lines, m: one beam diameter, so lines touch."""

SCAN_BEAM_RADIUS_M = 100e-6
"""Beam radius on this task, m."""

SCAN_LINES_Y_M = (0.3e-3, 0.5e-3, 0.7e-3)
SCAN_X_RANGE_M = (0.5e-3, 2.5e-3)


def serpentine_waypoints_m():
    """Corners of the hatch: along x, up one hatch spacing, back along x, ..."""
    start, end = SCAN_X_RANGE_M
    points = []
    for line, y in enumerate(SCAN_LINES_Y_M):
        xs = (start, end) if line % 2 == 0 else (end, start)
        points += [(xs[0], y), (xs[1], y)]
    return np.array(points)


class ScanTrackTask:
    """Three 2 mm hatch lines 200 µm apart on the paper's bed, scanned with a 100 µm beam
    at up to 0.1 m/s, braking to 0.01 m/s at every corner. Targets are the particles whose centres the beam has
    passed within its radius."""

    name = "ScanTrack"
    default_control_dt_s = 1e-3
    default_max_power_w = 2.0
    beam_radius_m = SCAN_BEAM_RADIUS_M
    beam_moves = True
    targets_accumulate = True
    path_feature_names = ("path_progress", "direction_x", "to_next_corner")

    def __init__(self):
        self.waypoints_m = serpentine_waypoints_m()
        segments = np.diff(self.waypoints_m, axis=0)
        self._segment_lengths = np.linalg.norm(segments, axis=1)
        self._cumulative = np.concatenate([[0.0], np.cumsum(self._segment_lengths)])
        self.path_length_m = float(self._cumulative[-1])
        self._time_grid_s, self._distance_grid_m = self._speed_schedule()
        self._centers, self._features = ArrayMemo(), ArrayMemo()
        self.default_episode_time_s = float(self._time_grid_s[-1])

    def _speed_schedule(self):
        """Arc length against time for a beam that brakes into and accelerates out of every
        corner: v(s) = min(v_max, √(v_c² + 2·a·d)), d the distance to the nearer corner."""
        distance = np.linspace(0.0, self.path_length_m, 40001)
        segment = np.clip(np.searchsorted(self._cumulative, distance, side="right") - 1, 0, len(self._segment_lengths) - 1)
        to_corner = np.minimum(distance - self._cumulative[segment], self._cumulative[segment + 1] - distance)
        speed = np.minimum(SCAN_SPEED_M_S, np.sqrt(CORNER_SPEED_M_S**2 + 2.0 * SCANNER_ACCELERATION_M_S2 * to_corner))
        time = np.concatenate([[0.0], np.cumsum(np.diff(distance) / (0.5 * (speed[1:] + speed[:-1])))])
        return time, distance

    default_preheat_c = SCAN_PREHEAT_C

    def build_scene(self, preheat_c):
        return paper_scene(preheat_c=preheat_c, power_w=0.0, beam_radius_m=SCAN_BEAM_RADIUS_M,
                           beam_center_m=tuple(self.waypoints_m[0]))

    def _segment(self, elapsed_s):
        distance = np.interp(np.asarray(elapsed_s, dtype=float), self._time_grid_s, self._distance_grid_m)
        segment = np.clip(np.searchsorted(self._cumulative, distance, side="right") - 1, 0, len(self._segment_lengths) - 1)
        return distance, segment

    def beam_center_m(self, elapsed_s):
        """Beam centres at the given times, ``(B, 2)`` m (the same times every episode:
        memoised; do not write to the result)."""
        elapsed_s = np.asarray(elapsed_s, dtype=float)
        return self._centers.get(elapsed_s, lambda: self._beam_center_m(elapsed_s))

    def _beam_center_m(self, elapsed_s):
        distance, segment = self._segment(elapsed_s)
        along = (distance - self._cumulative[segment]) / self._segment_lengths[segment]
        start, end = self.waypoints_m[segment], self.waypoints_m[segment + 1]
        return start + along[:, None] * (end - start)

    def beam_substeps(self, control_dt_s):
        return max(1, int(np.ceil(SCAN_SPEED_M_S * control_dt_s / PAPER_PARTICLE_RADIUS_M)))

    def path_features(self, elapsed_s):
        """Progress, direction and distance to the next corner at the given times (memoised)."""
        elapsed_s = np.asarray(elapsed_s, dtype=float)
        return self._features.get(elapsed_s, lambda: self._path_features(elapsed_s))

    def _path_features(self, elapsed_s):
        distance, segment = self._segment(elapsed_s)
        direction = np.sign(self.waypoints_m[segment + 1, 0] - self.waypoints_m[segment, 0])
        to_corner = (self._cumulative[segment + 1] - distance) / np.max(self._segment_lengths)
        return np.stack([distance / self.path_length_m, direction, to_corner], axis=1)
