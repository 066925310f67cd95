"""How many particles an active region would have to integrate, measured on whole-bed runs.

An active region integrates only the particles whose temperature can differ from a cheap
far-field description by more than a tolerance, plus a halo as wide as a control step's
stencil reach. How small it can be depends on the far field, so this module measures it
for two of them on an env's own episodes, from whole-bed temperatures:

- **frozen**: the far field is the bed as the episode started. A particle must be
  integrated from the first step at which it has moved by more than the tolerance;
- **superposition**: the far field is the bed's free response (the same episode, same
  seed, with the laser off), so the region holds only the particles the laser itself
  moved by more than the tolerance. The free response still has to be computed for the
  whole bed; what this share bounds is the laser's part, the only one that needs the
  beam's substeps and error control.

A particle once in the region stays in it (the region grows as the heat spreads). The
region that integrates a step is the one known before it, widened by a halo of every
particle within ``reach`` contacts, ``reach`` the heat-rate passes of a control step (an
explicit pass carries heat one contact further), plus any particle that deviates within
the step regardless. Both shares are averaged over the episode's steps and read at its
end.
"""

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np


class RegionShares(NamedTuple):
    """Shares of the bed's particles (0–1) an active region holds for one far field:
    ``mean`` over the steps of an episode, ``end`` at its last step."""

    mean: float
    end: float


def episode_temperatures_k(env, seed, actions):
    """Every particle's temperature, K, at the reset and after each of ``actions``
    (``(steps + 1, N)``), stopping where the episode ends, and the heat-rate passes the
    integrator took per step."""
    env.reset(seed=seed)
    physics = env.unwrapped.physics
    integrator = physics.integrator
    passes_before = integrator.stages_taken
    temperatures = [physics.temperature_c[0] + 273.15]
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        temperatures.append(physics.temperature_c[0] + 273.15)
        if terminated or truncated:
            break
    steps = len(temperatures) - 1
    return np.array(temperatures), (integrator.stages_taken - passes_before) / max(steps, 1)


def contact_graph(env):
    """The bed's conduction graph with self-loops, as 0/1 int32 for products that count."""
    return env.unwrapped.physics.conduction_graph.astype(np.int32)


def grown_region_shares(deviation_k, tolerance_k, graph, reach):
    """The shares of :class:`RegionShares` for per-step deviations ``(steps + 1, N)``
    from a far field. The region that integrates step k is fixed before it: every
    particle that had deviated by more than ``tolerance_k`` by the step before, and its
    ``reach``-contact halo (where the step's passes can carry heat from them). A particle
    that deviates within step k without having been in it is added too, as the least a
    region that was right must have held."""
    exceeded = np.maximum.accumulate(np.abs(deviation_k) > tolerance_k, axis=0)
    if len(exceeded) < 2:
        raise ValueError("an episode of at least one step is needed to measure a region")
    shares = []
    for before, after in zip(exceeded[:-1], exceeded[1:]):
        region = before.astype(np.int32)
        for _ in range(reach):
            region = (graph @ region > 0).astype(np.int32)
        shares.append(np.mean((region > 0) | after))
    return RegionShares(float(np.mean(shares)), float(shares[-1]))


FAR_FIELDS = ("frozen", "superposition")
HALOS = ("halo", "no halo")


def region_shares(env_id, tolerance_k=0.05, seeds=(0, 1, 2, 3, 4), **env_kwargs):
    """``{far_field: {halo: [RegionShares per seed]}, "reach": [...]}`` for both
    :data:`FAR_FIELDS`, with and without the halo (:data:`HALOS`), from one episode of
    uniformly random actions per seed and the same episode with the laser off."""
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make(env_id, **env_kwargs)
    graph = contact_graph(env)
    results = {far_field: {halo: [] for halo in HALOS} for far_field in FAR_FIELDS}
    results["reach"] = []
    for seed in seeds:
        env.reset(seed=seed)  # the episode's length is drawn at its reset
        steps = env.unwrapped.physics.episode_steps
        actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(int(np.max(steps)), 1)).astype(np.float32)
        heated, passes = episode_temperatures_k(env, seed, actions)
        free, _ = episode_temperatures_k(env, seed, np.full_like(actions, -1.0))
        count = min(len(heated), len(free))
        reach = int(np.ceil(passes))
        deviations = {"frozen": heated[:count] - heated[0], "superposition": heated[:count] - free[:count]}
        for far_field, deviation in deviations.items():
            for halo, hops in zip(HALOS, (reach, 0)):
                results[far_field][halo].append(grown_region_shares(deviation, tolerance_k, graph, hops))
        results["reach"].append(reach)
    env.close()
    return results


TASKS = ("sls_env/StaticSpot-v1", "sls_env/ScanTrack-v1", "sls_env/LayerScan-v0")


def main(argv: Sequence[str] | None = None) -> int:
    import argparse
    from statistics import median

    parser = argparse.ArgumentParser(
        prog="python -m sls_env.cli.region",
        description="The share of the bed an active region would integrate over an episode of random power, "
        "for a frozen far field and for the free response (superposition), with and without the stencil's halo, "
        "measured on whole-bed runs of every task and printed as a Markdown table (median over seeds, each "
        "share averaged over the episode's steps; about 10 s on two cores).",
    )
    parser.add_argument("--tolerance-k", type=float, nargs="+", default=[0.05, 0.5, 2.0],
                        help="tolerances, K (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=5, help="episodes per task (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be a whole number ≥ 1, got {args.seeds}")
    for tolerance in args.tolerance_k:
        if not tolerance > 0.0:
            parser.error(f"--tolerance-k takes positive kelvin, got {tolerance}")
    print("| task | tolerance (K) | halo (contacts) | frozen, with halo | frozen, no halo | superposition, with halo "
          "| superposition, no halo |")
    print("|---|---|---|---|---|---|---|")
    for env_id in TASKS:
        for tolerance in args.tolerance_k:
            shares = region_shares(env_id, tolerance, tuple(range(args.seeds)))
            cells = [f"{median(share.mean for share in shares[far_field][halo]):.0%}"
                     for far_field in FAR_FIELDS for halo in HALOS]
            reach = int(median(shares["reach"]))
            print(f"| {env_id.split('/')[1]} | {tolerance:g} | {reach} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
