"""The observation-only MPC's state estimate: a Luenberger observer on the nominal linear
model per batch member and candidate sensor delay, with the laser's local gain estimated
on-line (:class:`sls_agents.controllers.mpc.ObservedMPCAgent`)."""

import numpy as np

SENSOR_NOISE_K = 1.0
"""The camera noise the observer assumes, K (one standard deviation per patch sample):
the middle of the 0–1.5 K the hardest test split draws (sls_env.tasks.randomization).
The observer never reads an episode's own draw."""

MODEL_ERROR_K = 3.0
"""The observer's prior on its own error at a patch sample, K: a bed whose absorptance
varies by tens of percent from place to place, an unknown conductivity (±35 % on the
hardest split) and the per-particle start noise. Against SENSOR_NOISE_K it sets how
much of an innovation is believed: 3² / (3² + 1²) = 90 %."""

PRIOR_GAIN_SIGMA = 0.3
"""Prior standard deviation of the laser's local effective gain (power gain × absorption
scale × the bed's local absorptance) about its nominal 1: the hardest test split's
0.64–1.5 global range, before any local unevenness."""

GAIN_MEMORY = 0.7
"""Share of the local gain's deviation from nominal kept per control step
(dimensionless): the beam moves about a beam radius a step, onto powder whose
absorptance is its own (the envs' uneven beds vary over 0.2–0.8 mm), so what was
learnt a few steps back fades to the prior, as does its confidence."""

UNCERTAINTY_SIGMAS = 2.0
"""The hot constraints use a gain this many standard deviations above its estimate,
for the steps ahead and for the heat of the steps the delayed camera has not yet shown."""

GAIN_RANGE = (0.5, 2.5)
"""Bounds on the estimated gain (dimensionless), against a filter fed nonsense; the
hot constraints never plan on less than nominal (see ObservedMPCAgent)."""

CORRECTION_REACH = 1.0
"""Width of the kernel that spreads a patch sample's correction to its neighbours, in
units of the patch's sample spacing (a sample speaks for the particles around it, and
for those between samples half each)."""

CORRECTION_PRIOR = 0.2
"""Weight of 'no correction' in that spreading (dimensionless, against a weight of 1 at
a sample's own particle): a particle far from every sample keeps its prediction."""


class Observer:
    """One member's state estimate for one candidate sensor delay d (0 to 2 steps).

    A Luenberger observer on the nominal linear model: the estimate is propagated with
    the commanded powers at the current local gain estimate η̂; each observation, which
    shows the patch d steps ago, corrects the estimate of that time by
    MODEL_ERROR_K² / (MODEL_ERROR_K² + SENSOR_NOISE_K²) of the innovation at the patch's
    particles, spread to their neighbours by a Gaussian kernel (:func:`_spread`), and the
    correction is carried to the present exactly through the model's modes (the states
    of the last d steps are kept for it). η̂ is a scalar Kalman filter on the
    innovation's projection on the heat the last step's laser put into the patch; it
    fades towards its prior by GAIN_MEMORY a step, so it follows the beam over an uneven
    bed.
    """

    def __init__(self, model, start_k, delay):
        self.model = model
        self.delay = delay
        start = model.to_modes(start_k)
        # the modal state at each of the last delay + 1 steps, newest last, with the unit-gain
        # heat the step before each put in
        self.states = [start]
        self.heats = [np.zeros(model.count)]
        self.gain = 1.0
        self.gain_variance = PRIOR_GAIN_SIGMA**2
        self.score = 0.0  # Σ of squared normalised innovations: the likelihood's test of d

    def advance(self, power_w, deposit_modes, remainder_modes, substeps):
        """Carry the estimate over one control step at the commanded ``power_w`` W, given
        the step's unit-W deposits in modes ``(N, K)`` (laser schedule applied) and the
        radiative remainder ``(N,)``."""
        decay, phi = self.model.substep_factors(substeps)
        state, heat = self.states[-1].copy(), np.zeros(self.model.count)
        for substep in range(substeps):
            state = decay * state + phi * (remainder_modes + self.gain * power_w * deposit_modes[:, substep])
            heat = decay * heat + phi * power_w * deposit_modes[:, substep]
        self.states.append(state)
        self.heats.append(heat)
        del self.states[:-(self.delay + 1)], self.heats[:-(self.delay + 1)]
        # the new step's powder is only partly the last one's: back towards the prior
        self.gain = 1.0 + GAIN_MEMORY * (self.gain - 1.0)
        self.gain_variance = GAIN_MEMORY**2 * self.gain_variance + (1.0 - GAIN_MEMORY**2) * PRIOR_GAIN_SIGMA**2

    def see(self, patch_rows, observed_k, valid, positions_m, spacing_m):
        """Read an observation of the patch ``delay`` steps ago: ``patch_rows`` the
        particles it showed, ``observed_k`` ``(49,)`` their temperatures as seen (K),
        ``valid`` the samples inside the camera's range. Updates the gain and the score
        and returns the state correction of that time, ``(N,)`` K, for :meth:`apply`."""
        age = min(self.delay, len(self.states) - 1)
        index = len(self.states) - 1 - age
        rows = patch_rows[valid]
        if not len(rows):
            return np.zeros(self.model.count)
        out_of = self.model.out_of_modes(rows)
        predicted = out_of @ self.states[index]
        innovation = observed_k[valid] - predicted
        noise = SENSOR_NOISE_K**2 + MODEL_ERROR_K**2
        self.score += float(innovation @ innovation) / noise
        heat = out_of @ self.heats[index]
        energy = float(heat @ heat)
        if energy > 1e-6:
            # η̂ from the innovation's share along the laser's own footprint in the patch.
            # The samples' errors are one field, not independent draws (an uneven bed, a
            # conductivity off nominal), so the patch counts as one measurement: its noise
            # is the samples' count times one sample's
            pooled = noise * len(rows)
            gain_k = self.gain_variance * energy + pooled
            self.gain = float(np.clip(self.gain + self.gain_variance * float(heat @ innovation) / gain_k, *GAIN_RANGE))
            self.gain_variance *= pooled / gain_k
        share = MODEL_ERROR_K**2 / noise
        local, values = _spread(positions_m, rows, share * innovation, spacing_m)
        correction = np.zeros(self.model.count)
        correction[local] = values
        return correction

    def apply(self, correction_modes, step_decay):
        """Add a correction, in modal form, to the state of the time the last observation
        showed, and carry it to the present: each later state gains it decayed by
        e^{λΔt} per step, as the linear model would have carried it."""
        index = len(self.states) - 1 - min(self.delay, len(self.states) - 1)
        for later in range(index, len(self.states)):
            self.states[later] = self.states[later] + correction_modes * step_decay ** (later - index)

    def unseen_heat_modes(self, step_decay):
        """The laser heat (at unit gain, modal form) of the steps since the image the
        latest observation showed: what a wrong gain has put into the bed unseen."""
        unseen = np.zeros(self.model.count)
        for age, heat in enumerate(reversed(self.heats[len(self.heats) - self.delay:] if self.delay else [])):
            unseen = unseen + heat * step_decay**age
        return unseen


def _spread(positions_m, rows, values, spacing_m):
    """A correction known at the particles ``rows`` spread to every particle within three
    kernel widths of them: ``(particles, values)``, by Gaussian weights with a weight
    CORRECTION_PRIOR on zero (so it fades away from the samples)."""
    width = CORRECTION_REACH * spacing_m
    known = positions_m[rows, :2]
    lower, upper = known.min(axis=0) - 3.0 * width, known.max(axis=0) + 3.0 * width
    xy = positions_m[:, :2]
    local = np.flatnonzero(np.all((xy >= lower) & (xy <= upper), axis=1))
    distance2 = ((xy[local, None, :] - known[None, :, :]) ** 2).sum(axis=2)
    weight = np.exp(-0.5 * distance2 / width**2)
    return local, (weight @ values) / (CORRECTION_PRIOR + weight.sum(axis=1))
