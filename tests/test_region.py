"""The active-region shares sls-bench reports: their definition on small graphs, and
what they must be where the laser never fires."""

import numpy as np
from scipy import sparse

from sls_env.cli.region import RegionShares, grown_region_shares, region_shares


def path_graph(count):
    """A chain 0–1–…–(count − 1), self-loops included, as contact_graph builds it."""
    ones = np.ones(count - 1)
    graph = sparse.diags([ones, np.ones(count), ones], [-1, 0, 1], format="csr")
    return (graph != 0).astype(np.int8)


def test_the_region_grows_by_its_halo_and_never_shrinks():
    graph = path_graph(10)
    deviation = np.zeros((4, 10))
    deviation[1, 4] = 0.2  # particle 4 moves past the tolerance in step 1, then comes back
    shares = grown_region_shares(deviation, 0.05, graph, reach=2)
    # step 1: particle 4 alone (nothing was known before it); steps 2 and 3: particles 2..6
    assert shares == RegionShares((0.1 + 0.5 + 0.5) / 3, 0.5)


def test_an_episode_without_a_step_has_no_region():
    import pytest

    with pytest.raises(ValueError, match="at least one step"):
        grown_region_shares(np.zeros((1, 3)), 0.05, path_graph(3), reach=1)


def test_a_deviation_at_the_tolerance_stays_outside():
    graph = path_graph(4)
    deviation = np.zeros((3, 4))
    deviation[1:, 0] = 0.05
    deviation[2, 3] = -0.06
    shares = grown_region_shares(deviation, 0.05, graph, reach=0)
    assert shares.mean == 0.125 and shares.end == 0.25


def test_with_the_laser_off_the_laser_moves_nothing(monkeypatch):
    # an episode of power 0 is its own free response: the superposition region stays empty,
    # while the frozen far field still has to follow the bed's own relaxation
    import sls_env.cli.region as region

    monkeypatch.setattr(region.np.random, "default_rng",
                        lambda seed: type("Off", (),
                                          {"uniform": staticmethod(lambda low, high, size: np.full(size, -1.0))})())
    shares = region_shares("sls_env/StaticSpot-v1", 0.05, seeds=(3,))
    assert shares["superposition"] == {"halo": [RegionShares(0.0, 0.0)], "no halo": [RegionShares(0.0, 0.0)]}
    assert shares["frozen"]["halo"][0].end > 0.5


def test_the_conduction_graph_is_the_operators_pattern():
    import gymnasium as gym

    import sls_env  # noqa: F401

    env = gym.make("sls_env/StaticSpot-v1")
    graph = env.unwrapped.physics.conduction_graph
    count = len(env.unwrapped.physics.radii_m)
    assert graph.shape == (count, count) and graph.diagonal().all()
    assert (graph != graph.T).nnz == 0  # conduction is mutual
    # the paper's lattice: at most four in-plane neighbours besides itself
    assert graph.sum(axis=1).max() <= 5
