"""LayerScan-v0, -v1 and -v2: a hatch of one layer of the physical PA12 bed at machine
speeds (v1: scanned as a machine's scanner controller runs it; v2: observed by a
machine's sensors)."""

import os

from ..tasks.layer_scan import LayerScanTask, MachineLayerScanTask, MachineSensorLayerScanTask
from ..tasks.machine_sensors import PATH_START
from . import _docs
from .base import SinterEnv, SinterVectorEnv
from .bed_draw import BedBank, DrawsBed, bank_files, refuse_bank

_DOC = """
    ## Description
    The physical PA12 scene as first released
    (`sls_env.dem.physical.first_release_scene`): a settled, polydisperse 3D bed of
    5000 spheres (d50 = 60 µm, 0.35 mm deep below its mean surface, over 3 × 1.2 mm)
    on a powder substrate at 172 °C, with the beam absorbed through the bed's depth (absorptance
    0.95, no fitted fraction), conduction through the contacts and the gas between
    them, the latent heat of melting and the consolidation of molten powder. A 0.4 mm
    CO₂ beam of up to `max_power_w` (30 W) scans a hatch at machine speed: at "easy"
    three 2 mm vectors 0.25 mm apart as a serpentine at up to 2 m/s, braking to
    0.2 m/s at the corners (10⁴ m/s²). The power is set every 0.1 ms, the time the beam
    takes to move one beam radius. Harder levels draw the number, length, spacing,
    orientation and order of the vectors and the top speed (0.8–3.5 m/s in test).
    The targets are the particles of the fresh layer, the 0.12 mm under the bed's local
    surface, that the lit beam passes over (the powder below shows through gaps between
    the top particles, but it is the earlier layers'). A target counts as consolidated
    once it has melted through: its temperature has passed 198 °C, the end of PA12's DSC
    peak (molten powder then densifies over the seconds the bed is held hot); every
    particle above 300 °C counts as degraded. The
    window in the observation and the reward below is therefore 198–300 °C.
""" + _docs.ACTION + _docs.OBSERVATION + """    LayerScan adds the path features of ScanTrack
    (`sls_env.tasks.hatch.PATH_FEATURES`, entries 55–59; speed over the scanner's top
    speed of 5 m/s).
""" + _docs.REWARD + _docs.RANDOMISATION + """
    On this bed `absorption_scale` multiplies a measured absorptance (0.95), so its
    draws stop at 1/0.95, where the bed would take all the light the beam delivers;
    what it does not take is booked as reflected.
""" + _docs.validated_range(LayerScanTask(), """
    ## Validated Range
    `physical_scene()`, nothing fitted: `sls-physics` (docs/physics.md) closes its
    energy books, matches its surface rise in the linear regime to a continuum
    half-space of the bed's own conductivity within 15 %, checks the melting plateau
    against m·L/P and scans hatches across PA12's 0.02–0.04 J/mm² window (10–20 W at
    2 m/s).
""") + """
    ## Starting State
    The bed at `preheat_c` (default 172 °C) with the same per-particle jitter as the
    other tasks; the beam starts at the first vector's start.

    ## Episode End
    Terminated 1 ms after the beam finishes its path; truncated earlier only by
    `max_episode_steps` or a shorter `episode_time`.
""" + _docs.EPISODE_CLOCK + """
    ## Arguments
    - `episode_time` (default None: the path's duration plus """ + f"{LayerScanTask.cooldown_s * 1e3:g}" + """ ms);
""" + _docs.arguments(LayerScanTask()) + """
    ## Version History
""" + _docs.SEVERITY_KEYS + _docs.DECOMPOSITION_KEYS + _docs.DEPRECATED_DAMAGE_KEY + """\
    - v0: initial release. Revised before any result for it was published:
      `energy_absorbed_j` counts the substrate's share, `absorption_scale` draws stop at
      1/0.95, an uneven bed's field lifts no particle's absorptance past 1, and the
      targets are the fresh layer's (before, every lit particle that showed from above
      through the gaps, down to the bed's bottom, was one), which entry 51 and
      `info["window_fraction"]` count under the beam.
"""


class LayerScanEnv(SinterEnv):
    __doc__ = "Consolidate a hatch of one process-scale layer without degrading any of it.\n" + _DOC
    task_class = LayerScanTask


class LayerScanVectorEnv(SinterVectorEnv):
    __doc__ = "LayerScan-v0 natively batched: `num_envs` episodes on one shared bed.\n" + _DOC
    task_class = LayerScanTask


_MACHINE_ARGUMENTS = """\
    - `skywriting` (default True): laser-off run-ins and run-outs at every vector; False:
      the beam brakes at the vector ends with the laser on;
    - `bed_path` (default None: the shipped bed): another settled packing of the same
      recipe to scan, an .npz of `python -m sls_env.dem.process_bed --seed S`, e.g. a
      bed of the bank no agent was fitted on (`sls_env.dem.bed_bank.bank_bed_path`);
      a vector env's members share it;
    - `bed_bank` (default None; single envs only): a bed drawn per episode, from "train"
      or "test" (the shipped bank's halves, `sls_env.dem.bed_bank.BANK_SEEDS`) or a
      sequence of bed files; the reset's info names it (`info["bed"]`), and an episode
      of seed s plays what the env with that `bed_path` plays at seed s (`sls_env.envs.bed_draw`);
"""
"""The arguments of the machine versions' scanner and bed (LayerScan-v1 and -v2)."""

class _MachineEnv(DrawsBed, SinterEnv):
    """The machine versions' single env: the keywords of their scanner and bed
    (:data:`_MACHINE_ARGUMENTS`), a bank of beds drawn per episode among them."""

    def __init__(self, *args, skywriting: bool = True, bed_path: str | os.PathLike | None = None,
                 bed_bank: BedBank = None, **keywords) -> None:
        files = bank_files(bed_bank, bed_path)
        self.task_keywords = {"skywriting": skywriting, "bed_path": files[0] if files else bed_path}
        super().__init__(*args, **keywords)
        if files:
            self._build_bank(files)


class _MachineVectorEnv(SinterVectorEnv):
    """The machine versions' native vector env: their scanner's and bed's keywords, one
    bed for every member."""

    def __init__(self, *args, skywriting: bool = True, bed_path: str | os.PathLike | None = None,
                 bed_bank: BedBank = None, **keywords) -> None:
        refuse_bank(bed_bank)
        self.task_keywords = {"skywriting": skywriting, "bed_path": bed_path}
        super().__init__(*args, **keywords)


_DOC_V1 = """
    ## Description
    LayerScan-v0's bed, beam, hatches and window on the physical scene as it now stands
    (`sls_env.dem.physical_scene()`: PA 2200's material records, the bulk density of
    the powder in the machine, 463 kg/m³, the melt's own specific heat, and optics that
    realise their 140 µm penetration depth below the bed's mean surface), scanned as a
    machine's scanner controller runs a hatch
    (`sls_env.tasks.layer_scan.MachineLayerScanTask`). The beam
    moves between vectors in jumps with the laser off, at the scanner's jump speed
    (10 m/s; braking to 0.2 m/s at its turns, 10⁴ m/s²). With `skywriting` (the
    default, as machines run hatches: SCANLAB RTC5/RTC6 and RAYLASE SP-ICE-3 manuals,
    "Sky Writing") the mirror brakes and accelerates outside the part, laser off: every
    vector gets a run-in and a run-out along its axis of (v² − 0.2²) / (2 · 10⁴) m
    (0.2 mm at 2 m/s), the mirror turns at their outer ends, so the beam crosses every
    vector at its marking speed and the laser is on exactly over the vectors. Without
    it (`skywriting=False`) the beam brakes to 0.2 m/s at every vector end with the
    laser on, and that turnaround is the controller's to compensate. A beam substep the
    laser switches in delivers for its lit part only, so the energy delivered is the
    power times the time the beam spends on the vectors. The targets are the fresh
    layer's particles (the 0.12 mm under the bed's local surface) under the lit
    vectors; the jumps and sky-writing runs light none. A target counts as
    consolidated once it has melted through (198 °C); every particle above 300 °C
    counts as degraded. The controller decides the power along the vectors; a power it
    commands while the laser is off delivers nothing (entry 60 says when).
""" + _docs.ACTION + _docs.OBSERVATION + """    LayerScan-v1 adds the path features of ScanTrack
    (`sls_env.tasks.hatch.PATH_FEATURES`, entries 55–59: progress, heading (x, y),
    distance to the next waypoint, a corner or where the laser switches, over the
    longest segment, and speed over the scanner's top speed of 5 m/s, 1 on a jump),
    and
    - 60: the share of the coming control step with the laser on, in [0, 1]
      (`sls_env.tasks.hatch.LASER_FEATURE`): 0 on a jump or a sky-writing run.
""" + _docs.REWARD + _docs.RANDOMISATION + """
    On this bed `absorption_scale` multiplies a measured absorptance (0.95), so its
    draws stop at 1/0.95, where the bed would take all the light the beam delivers;
    what it does not take is booked as reflected.
""" + _docs.validated_range(MachineLayerScanTask(), """
    ## Validated Range
    `physical_scene()`, nothing fitted: `sls-physics` (docs/physics.md) closes its
    energy books, checks its attenuation below the mean surface against the declared
    depth, matches its surface rise in the linear regime to a continuum half-space fed
    A·P and the declared optics within 15 % (and fails beds whose depth is 30 % off),
    compares its conductivity and bulk density with published measurements, shows how
    far its results move over the assumed values, and scans this env's hatch across
    PA12's 0.02–0.04 J/mm² window with decomposition by PA12's kinetics beside the
    300 °C edge.
""") + """
    ## Starting State
    The bed at `preheat_c` (default 172 °C) with the same per-particle jitter as the
    other tasks; the beam starts at the first vector's run-in (its start without sky
    writing).

    ## Episode End
    Terminated 1 ms after the beam finishes its path; truncated earlier only by
    `max_episode_steps` or a shorter `episode_time`.
""" + _docs.EPISODE_CLOCK + """
    ## Arguments
""" + _MACHINE_ARGUMENTS + """\
    - `episode_time` (default None: the path's duration plus """ + f"{LayerScanTask.cooldown_s * 1e3:g}" + """ ms);
""" + _docs.arguments(MachineLayerScanTask()) + """
    ## Version History
""" + _docs.SEVERITY_KEYS + """\
    - v1: `info["degraded_fraction"]`, deprecated in v0 for `info["degraded_per_target"]`
      (the same value), is gone.
    - v1: the scanner moved from the first versions' to a machine's. In v0 the steps
      between serpentine vectors were lit and the beam braked to 0.2 m/s at every
      vector end with the laser on, so the turnarounds took up to ten times a vector's
      energy per length: at 10 and 15 W nearly every target that passed 300 °C lay
      within 0.25 mm of a vector end. Machines' controllers switch the laser off on
      jumps and sky-write. Now: laser-off jumps, sky writing by default (`skywriting`),
      energy delivered for the lit part of a switching substep only, targets under the
      lit vectors only, and observation entry 60 (the coming step's lit share).
    - v1: the physical scene's optics and material revised after an audit against a
      continuum model and the literature. Optics: v0's extinction length in the solid
      (δ_s = φ_ray·δ_bed, the depth counted from each ray's own first surface) realised
      176 µm below the rough bed's mean surface where 140 µm is declared, and passed
      13 % of the entering light to the substrate against Beer–Lambert's 8 %; fed A·P
      and the declared optics, a continuum rose 24 % above the bed. Now δ_s (74 µm) is
      solved so that the bed's mean attenuation below its mean surface realises 140 µm
      (`sls_env.dem.attenuation`); the continuum check passes at −8 %. Material: PA
      2200's records with their sources (`sls_env.dem.pa2200`), the melt's own 2.3
      kJ/(kg·K) by a mixture rule through the melted fraction, where v0 kept the
      solid's 1700 J/(kg·K); and the bulk density measured in the machine (463 kg/m³,
      the particles' density lowered to hold it over the settled packing), where v0's
      spheres held 540 kg/m³, 17 % more heat capacity per volume. Together they raise a
      linear-regime surface rise by 40 %; at 15 W the nominal hatch melts 74 % of its
      targets through and takes 9 % past 300 °C (v0: 79 % and 13 %, with its lit
      links and braking).
    - v0: the first versions' scanner; see `sls_env.envs.layer_scan.LayerScanEnv`.
"""


class LayerScanV1Env(_MachineEnv):
    __doc__ = "Consolidate a hatch of one process-scale layer, scanned as a machine scans it.\n" + _DOC_V1
    task_class = MachineLayerScanTask


class LayerScanV1VectorEnv(_MachineVectorEnv):
    __doc__ = "LayerScan-v1 natively batched: `num_envs` episodes on one shared bed.\n" + _DOC_V1
    task_class = MachineLayerScanTask


_DOC_V2 = """
    ## Description
    LayerScan-v1's scene, scanner, hatches, window, reward and physics, observed as a
    machine observes a scan: an off-axis thermal image of the beam's neighbourhood wide
    enough to show the previous vector's trace, and a coaxial emission signal from the
    spot, each a sensor with its own delay and noise, in place of v1's camera patch and
    the episode's summaries (window, unsintered and degraded shares, the hottest
    target), which no machine measures. The bed's uneven absorptance varies over
    0.2–0.8 mm, where v1's patch spans ±0.3 mm: the image's ±0.6 mm shows how the last
    vector took the same power. The coaxial detector looks where the mirror points on
    the jumps and sky-writing runs too.
""" + _docs.ACTION + _docs.machine_observation(MachineSensorLayerScanTask()) + f"""\
    LayerScan-v2 adds the path features of LayerScan-v1
    (`sls_env.tasks.hatch.PATH_FEATURES`, entries {PATH_START}–{PATH_START + 4}: progress, heading (x, y),
    distance to the next waypoint over the longest segment, and speed over the
    scanner's top speed of 5 m/s, 1 on a jump), and
    - {PATH_START + 5}: the share of the coming control step with the laser on, in [0, 1]
      (`sls_env.tasks.hatch.LASER_FEATURE`): 0 on a jump or a sky-writing run.
""" + _docs.REWARD + _docs.RANDOMISATION + """
    On this bed `absorption_scale` multiplies a measured absorptance (0.95), so its
    draws stop at 1/0.95, where the bed would take all the light the beam delivers;
    what it does not take is booked as reflected. The camera's `camera_noise_k` and
    `camera_delay_steps` and the coaxial signal's `coax_noise_k` and `coax_delay_steps`
    replace v1's `sensor_noise_k` and `sensor_delay_steps`.
""" + _docs.validated_range(MachineSensorLayerScanTask(), """
    ## Validated Range
    As LayerScan-v1: `physical_scene()`, nothing fitted (docs/physics.md).
""") + """
    ## Starting State
    As LayerScan-v1.

    ## Episode End
    Terminated at the close of the first step after the path from which no particle can
    still pass 300 °C (the bed's hottest particle below it: with the laser off,
    conduction and cooling cannot raise the bed's maximum), at the latest 20 ms after
    the path; truncated earlier only by `max_episode_steps` or a shorter `episode_time`.
""" + _docs.EPISODE_CLOCK.replace("entry 50", f"entry {PATH_START - 1}") + """
    ## Arguments
""" + _MACHINE_ARGUMENTS + """\
    - `episode_time` (default None: the path's duration plus """ + f"{LayerScanTask.cooldown_s * 1e3:g}" + """ ms);
""" + _docs.arguments(MachineSensorLayerScanTask()) + """
    ## Version History
    - v2: observed by a machine's sensors (`sls_env.tasks.machine_sensors`): a 13 × 13
      thermal image spanning ±0.6 mm and a coaxial emission signal, each with its own
      per-episode delay and noise; v1's 7 × 7 patch of ±0.3 mm and its window,
      unsintered, degraded and hottest-target entries are gone. The reward charges the
      damage's severity (weight 2, the damage term's: `sls_env.tasks.reward`), and the
      cool-down runs until no particle can still pass 300 °C, at most 20 ms, where v1's
      fixed 1 ms ended a 15 W hatch with its hottest particle at 322 °C. Physics,
      scanner and hatches are v1's.
    - v1: see `sls_env.envs.layer_scan.LayerScanV1Env`.
"""


class LayerScanV2Env(_MachineEnv):
    __doc__ = "Consolidate a hatch of one process-scale layer, observed by a machine's sensors.\n" + _DOC_V2
    task_class = MachineSensorLayerScanTask


class LayerScanV2VectorEnv(_MachineVectorEnv):
    __doc__ = "LayerScan-v2 natively batched: `num_envs` episodes on one shared bed.\n" + _DOC_V2
    task_class = MachineSensorLayerScanTask
