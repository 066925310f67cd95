"""Every agent of the benchmark by name, once: the lists the commands, the tuning and the
report use are all read from :data:`AGENTS`.

A baseline's name is the key of its builder (:data:`sls_agents.controllers.registry.BASELINES`)
and of its entry in the tuned files; a learned agent's name is its model folder's
(``models/<EnvName>/<difficulty>/<algo>/``) and says how it was trained:
``ppo``, ``ppo-stack<N>`` (the last N observations stacked), ``ppo-residual`` (a
residual on the tuned feedback baseline that
:func:`sls_agents.learning.residual.choose_base` chooses on validation scores),
``ppo-residual-stack<N>``, ``ppo-lstm`` (recurrent PPO: an LSTM carries what earlier
observations showed) or ``ppo-lstm-residual``; ``ppo-cnn``, ``ppo-cnn-residual`` and their
``-stack<N>`` read the thermal image of a machine-sensor version through a small CNN
(:mod:`sls_agents.learning.image_policy`). A recurrent policy takes no frame stack: its
memory is the LSTM's state.
"""

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class AgentName:
    """One agent as the benchmark knows it."""

    name: str
    learned: bool = False
    """A trained policy (its models committed per training seed), not a controller."""
    tuned: bool = False
    """Its parameters are tuned on validation seeds and shipped in ``agents/tuned``."""
    open_loop: bool = False
    """Its power never depends on a measured temperature (the feedforward follows the
    beam's speed, which the scan path fixes in advance): a task it solves needs no feedback."""
    privileged: bool = False
    """It reads the simulator's true state and parameters: a reference, not deployable."""
    needs_image: bool = False
    """It reads the thermal image only the machine-sensor versions observe (``image_theta[r,c]``):
    trained by default only on those."""


AGENTS = (
    AgentName("best-constant", tuned=True, open_loop=True),
    AgentName("feedforward", tuned=True, open_loop=True),
    AgentName("pid", tuned=True),
    AgentName("pid+feedforward", tuned=True),
    AgentName("ilc", tuned=True),
    AgentName("open-loop-cem", tuned=True, open_loop=True),
    AgentName("mpc"),
    AgentName("mpc-privileged", privileged=True),
    AgentName("mpc-field-hidden", privileged=True),
    AgentName("ppo", learned=True),
    AgentName("ppo-stack4", learned=True),
    AgentName("ppo-residual", learned=True),
    AgentName("ppo-lstm", learned=True),
    AgentName("ppo-cnn", learned=True, needs_image=True),
)
"""The benchmark's agents in the order its tables list them. The tuned baselines are
tuned in this order too: the PID-plus-feedforward starts from the tuned feedforward, the
learning control across vectors from the tuned PID-plus-feedforward, the open-loop
schedule from the best constant power."""

BASELINE_NAMES = tuple(agent.name for agent in AGENTS if not agent.learned)
"""The baselines the benchmark is defined with, in the order tables list them."""

TUNED_BASELINES = tuple(agent.name for agent in AGENTS if agent.tuned)
"""The baselines whose parameters are tuned and shipped, in the order they are tuned."""

OPEN_LOOP_AGENTS = tuple(agent.name for agent in AGENTS if agent.open_loop)
"""The agents whose power ignores the measured temperatures."""

PRIVILEGED_AGENTS = tuple(agent.name for agent in AGENTS if agent.privileged)

LEARNED_ALGOS = tuple(agent.name for agent in AGENTS if agent.learned and not agent.needs_image)
"""What ``sls-benchmark run`` trains by default on every task: PPO on single observations, on the last
four, as a residual on the tuned feedback baseline, and recurrent PPO on single observations."""

IMAGE_ALGOS = tuple(agent.name for agent in AGENTS if agent.learned and agent.needs_image)
"""What ``sls-benchmark run`` trains by default besides :data:`LEARNED_ALGOS` on a task whose
observation holds a thermal image: PPO whose policy reads it through a CNN."""


def default_algos(has_image):
    """The learned agents ``sls-benchmark run`` trains when ``--algos`` is not given: those
    of :data:`IMAGE_ALGOS` too where the task observes a thermal image (``has_image``)."""
    return LEARNED_ALGOS + (IMAGE_ALGOS if has_image else ())

CONSTANT_REFERENCE = "best-constant"
PRIVILEGED_REFERENCE = "mpc-privileged"
"""The two baselines whose mean scores define the normalised score, 0 and 1."""

FIELD_HIDDEN_REFERENCE = "mpc-field-hidden"
"""The second reference: the privileged MPC without the absorptance field, so that the
gap to the privileged MPC splits into information (the field) and control."""

assert CONSTANT_REFERENCE in TUNED_BASELINES
assert {PRIVILEGED_REFERENCE, FIELD_HIDDEN_REFERENCE} <= set(PRIVILEGED_AGENTS)

ALGO_PATTERN = re.compile(r"^ppo(?:(-lstm)(-residual)?|(-cnn)?(-residual)?(?:-stack([1-9][0-9]*))?)$")
ALGO_NAMES = ("'ppo', 'ppo-residual', 'ppo-stack<N>', 'ppo-residual-stack<N>', 'ppo-lstm', "
              "'ppo-lstm-residual', 'ppo-cnn', 'ppo-cnn-residual', 'ppo-cnn-stack<N>' or 'ppo-cnn-residual-stack<N>'")

_RECURRENT_STACKED = re.compile(r"^ppo-lstm(-residual)?-stack[0-9]+$")
_RECURRENT_IMAGE = re.compile(r"^ppo-(lstm-cnn|cnn-lstm)")


def algo_match(algo):
    """The match of a learned agent's name, else a ValueError saying what names are."""
    match = ALGO_PATTERN.match(algo)
    if not match:
        hint = ""
        if _RECURRENT_STACKED.match(algo):
            hint = " (a recurrent policy remembers earlier observations in its LSTM and takes no frame stack)"
        elif _RECURRENT_IMAGE.match(algo):
            hint = " (the image CNN is trained with PPO only, not with recurrent PPO)"
        raise ValueError(f"learned agent name must be {ALGO_NAMES} with N ≥ 1, got {algo!r}{hint}")
    return match


def frame_stack_of(algo):
    """The frame stack a learned agent's name implies: ``ppo`` 1, ``ppo-stack<N>`` N."""
    return int(algo_match(algo).group(5) or 1)


def is_residual(algo):
    """Whether a learned agent's name says it is a residual policy (``ppo-residual…``, ``ppo-lstm-residual``)."""
    match = algo_match(algo)
    return bool(match.group(2) or match.group(4))


def is_recurrent(algo):
    """Whether a learned agent's name says it is a recurrent policy (``ppo-lstm…``)."""
    return bool(algo_match(algo).group(1))


def reads_image(algo):
    """Whether a learned agent's name says its policy reads the thermal image through a CNN (``ppo-cnn…``)."""
    return bool(algo_match(algo).group(3))


def training_flags(algo):
    """The sls-train flags a learned agent's name implies."""
    if is_recurrent(algo):
        return ["--recurrent"] + (["--residual"] if is_residual(algo) else [])
    return (["--frame-stack", str(frame_stack_of(algo))] + (["--residual"] if is_residual(algo) else [])
            + (["--image-policy"] if reads_image(algo) else []))
