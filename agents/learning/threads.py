"""One torch thread for the agents' small networks, kept while numba runs beside it.

torch's CPU build ships its own OpenMP runtime, and numba's OpenMP threading layer, when
it loads, uses that same runtime. Once torch has run a parallel op (building a policy
does), launching numba's threads (the first time a parallel kernel is loaded, which an
env's first steps do) sets the runtime's thread count back to numba's, every core, and
so silently undoes a ``torch.set_num_threads(1)`` made before it: the first training in
a process then ran its updates on every core, and the next, which set the count again
after numba's launch, on one. Alone on two cores that costs nothing measurable, but two
trainings side by side (two Ray workers, or a machine's other work) each fight for both
cores, and the first 98304-step PPO cell of a new process took 80 s instead of 35 s
(docs/scale-out.md). Launching numba's threads first and setting torch's count after
makes the setting hold.
"""


def one_torch_thread():
    """Launch numba's threading layer if it is not yet, then give torch one thread."""
    import numba
    import torch

    numba.get_num_threads()  # launches numba's threads now, so that they cannot reset torch's count later
    torch.set_num_threads(1)
