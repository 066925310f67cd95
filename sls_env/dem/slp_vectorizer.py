"""LLVM's SLP vectorizer, switched on while the kernels written for it compile.

numba turns off LLVM's superword-level-parallelism (SLP) vectorizer by default since
numba 0.57 (numba pull request 8852, after miscompilations reported in issues 8681 and
8705); its loop vectorizer stays on. The loop vectorizer packs the iterations of one
loop; the SLP vectorizer packs independent scalar operations of the same kind that sit
side by side, which is how the batched kernels here are written: a heat pass keeps each
member's row sum in a local of its own (eight members, eight locals, one fused
multiply-add each per entry) because numba keeps a small array in memory, and only the
SLP vectorizer turns those eight scalar chains into one eight-lane instruction. Each lane
does the same operations in the same order as the scalar code, so the results are the
same to the bit; what changes is the speed (the 8-member LayerScan heat pass, measured:
2.1× in isolation).

numba reads its ``SLP_VECTORIZE`` setting each time it builds an optimisation pipeline,
so :class:`SLPWhileCompiling` sets it for the duration of the compilation of each kernel
written for it (:data:`SLP_KERNELS`, and of what that compilation compiles on the way),
and restores it after: every other kernel, here or elsewhere in the process, keeps
numba's default. The vectorizer is kept to those kernels because the others gained
nothing from it (consolidation's, measured) while it lengthens every compilation. The
miscompilation guard is the test suite: every env's recorded trajectory
(``tests/test_recorded_trajectories.py``) and the kernels' agreement with their numpy
expressions are checked on the code compiled this way. A kernel loaded from the disk
cache runs whatever code the cache holds.
"""

from numba.core import config, event

SLP_KERNELS = frozenset({
    "sls_env.dem.kernels._heat_rows",
    "sls_env.dem.kernels._member_scaled_rows",
    "sls_env.envs.tracking.track_dose_eight",
})
"""The kernels written as eight scalar lanes side by side for the SLP vectorizer, by
module and name."""


class SLPWhileCompiling(event.Listener):
    """Sets numba's ``SLP_VECTORIZE`` to 1 from the start of the outermost compilation of
    a kernel named in ``kernels`` (``module.qualname``) to its end, and back to 0, where
    it was 0."""

    def __init__(self, kernels=SLP_KERNELS) -> None:
        self.kernels = frozenset(kernels)
        self._opened: list[bool] = []  # per compilation in progress: whether it switched SLP on
        self._saved = None

    def _ours(self, compile_event: event.Event) -> bool:
        function = getattr(compile_event.data.get("dispatcher"), "py_func", None)
        name = f"{getattr(function, '__module__', '')}.{getattr(function, '__qualname__', '')}"
        return name in self.kernels

    def on_start(self, compile_event: event.Event) -> None:
        # a setting already on (numba's own environment variable, another listener) is
        # left for whoever set it to restore
        opens = not config.SLP_VECTORIZE and not any(self._opened) and self._ours(compile_event)
        if opens:
            self._saved = config.SLP_VECTORIZE
            config.SLP_VECTORIZE = 1
        self._opened.append(opens)

    def on_end(self, compile_event: event.Event) -> None:
        if self._opened.pop():
            config.SLP_VECTORIZE = self._saved


_installed: SLPWhileCompiling | None = None


def vectorize_kernels() -> SLPWhileCompiling:
    """Install the process's listener (once; later calls return the same one)."""
    global _installed
    if _installed is None:
        _installed = SLPWhileCompiling()
        event.register("numba:compile", _installed)
    return _installed
