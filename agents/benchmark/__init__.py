"""The benchmark: every committed controller on the same test seeds (``sls-benchmark``,
:mod:`sls_agents.benchmark.cli`), run cell by cell in this process or on Ray, its
bootstrap statistics and markdown report, and the comparisons and measurements around
it: ``sls-eval``, the behaviour figure, the training curves, the PPO throughput of
``sls-bench``'s rows e and f, and the scale-out measurement."""
