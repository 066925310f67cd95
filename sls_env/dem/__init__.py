"""The discrete-element thermal engine: scenes, effects and the simulator that runs them.

``physical_scene`` (the process-scale PA12 scene) is importable from here; it is loaded on
first use, so that importing one engine module does not read the shipped bed.

Importing the engine installs the notice a terminal shows while its kernels compile
(:mod:`.compilation`), the lock that keeps their disk cache whole when several
processes compile at once, and numba's threads, which a kernel loaded from that cache
needs launched before it runs (:mod:`.kernel_cache`), and LLVM's SLP vectorizer for
the kernels' own compilations (:mod:`.slp_vectorizer`).
"""

from .compilation import announce_compilation
from .kernel_cache import launch_threading_layer, lock_kernel_cache
from .slp_vectorizer import vectorize_kernels

announce_compilation()
vectorize_kernels()
lock_kernel_cache()
launch_threading_layer()


def __getattr__(name):
    if name == "physical_scene":
        from .physical import physical_scene

        return physical_scene
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
