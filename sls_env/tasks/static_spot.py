"""StaticSpot: the paper's static beam; bring its footprint into the window and hold it."""

import numpy as np

from ..dem.paper import PAPER_BEAM_CENTER_M, PAPER_BEAM_RADIUS_M, paper_scene


class StaticSpotTask:
    """The calibrated paper scene with a beam fixed at (1.5, 0.5) mm. Targets are the
    particles whose centres lie inside the 200 µm beam."""

    name = "StaticSpot"
    default_control_dt_s = 1e-3
    default_episode_time_s = 50e-3
    default_max_power_w = 2.0
    default_preheat_c = 170.0
    beam_radius_m = PAPER_BEAM_RADIUS_M
    beam_moves = False
    targets_accumulate = False
    path_feature_names = ()

    def build_scene(self, preheat_c):
        return paper_scene(preheat_c=preheat_c, power_w=0.0)

    def beam_center_m(self, elapsed_s):
        return np.broadcast_to(np.asarray(PAPER_BEAM_CENTER_M), (len(elapsed_s), 2))

    def beam_substeps(self, control_dt_s):
        return 1

    def path_features(self, elapsed_s):
        return np.zeros((len(elapsed_s), 0))
