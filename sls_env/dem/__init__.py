"""The discrete-element thermal engine: scenes, effects and the simulator that runs them.

``physical_scene`` (the process-scale PA12 scene) is importable from here; it is loaded on
first use, so that importing one engine module does not read the shipped bed.

Importing the engine installs the notice a terminal shows while its kernels compile
(:mod:`.compilation`) and the lock that keeps their disk cache whole when several
processes compile at once (:mod:`.kernel_cache`).
"""

from .compilation import announce_compilation
from .kernel_cache import lock_kernel_cache

announce_compilation()
lock_kernel_cache()


def __getattr__(name):
    if name == "physical_scene":
        from .physical import physical_scene

        return physical_scene
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
