"""sls-train's SB3 callbacks: the sintering metrics logged beside the return, the
periodic evaluation on the same validation episodes with one console line each, saves
that store no path of this machine, and the stop at a rollout's boundary on Ctrl-C."""

import numpy as np

SINTERING_METRICS = ("sintered_without_degradation", "degraded_per_target", "energy_delivered_j")
"""The physical metrics of each finished training episode, logged to TensorBoard under
``sintering/`` beside SB3's return: a higher return is worth nothing if it degrades more."""

LABELS = {"sintered_without_degradation": ("sintered without degradation {:.3f}", 1.0),
          "degraded_per_target": ("degraded per target {:.3f}", 1.0),
          "energy_delivered_j": ("energy {:.2f} mJ", 1e3)}
"""How an evaluation line names each of :data:`SINTERING_METRICS`, and the factor from
its unit to the printed one (energies in mJ, as every command prints them)."""


def sintering_logger():
    """An SB3 callback that records the means of :data:`SINTERING_METRICS` over the
    episodes that ended since the last log."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SinteringLogger(BaseCallback):
        def _on_step(self):
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if done:
                    for name in SINTERING_METRICS:
                        if name in info:
                            self.logger.record_mean(f"sintering/{name}", float(info[name]))
            return True

    return SinteringLogger()


def evaluation_line(step, returns, scores):
    """One evaluation as sls-train prints it: the step, the mean return ± its standard
    deviation over the validation episodes and their sintering means."""
    line = f"eval at step {step}: return {np.mean(returns):.3f} ± {np.std(returns):.3f}"
    if scores:
        line += "; " + ", ".join(LABELS[name][0].format(value * LABELS[name][1]) for name, value in scores.items())
    return line



def reseeded_eval_callback(eval_venv, seed, print_lines=False, **kwargs):
    """SB3's EvalCallback, but every evaluation runs the same validation episodes: the
    eval env is seeded with ``seed`` (env i: ``seed + i``) before each one. SB3 seeds it
    once, so each later evaluation would go on with the episodes after the last. Each
    evaluation's sintering means are kept in ``scores``, and with ``print_lines``
    printed with its return as one line (:func:`evaluation_line`)."""
    from stable_baselines3.common.callbacks import EvalCallback

    class ReseededEvalCallback(EvalCallback):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.scores = []  # one dict of sintering means per evaluation
            self._ended = []  # the infos of the episodes the evaluation under way finished

        def _log_success_callback(self, locals_, globals_):
            super()._log_success_callback(locals_, globals_)
            if locals_["done"]:
                self._ended.append(locals_["info"])

        def _on_step(self):
            evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if evaluating:
                self.eval_env.seed(seed)  # applied at the reset that starts the evaluation
                self._ended = []
            continue_training = super()._on_step()
            if evaluating:
                means = {name: float(np.mean([info[name] for info in self._ended]))
                         for name in SINTERING_METRICS if self._ended and all(name in info for info in self._ended)}
                self.scores.append(means)
                if print_lines:
                    print(evaluation_line(self.num_timesteps, self.evaluations_results[-1], means), flush=True)
            return continue_training

    return ReseededEvalCallback(eval_venv, **kwargs)


def path_free_saves():
    """An SB3 callback that clears the model's ``tensorboard_log`` once training has
    started: SB3 reads it only to set up its logger, and would otherwise store this
    machine's folder in every model saved (checkpoints, best and final)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class PathFreeSaves(BaseCallback):
        def _on_training_start(self):
            self.model.tensorboard_log = None

        def _on_step(self):
            return True

    return PathFreeSaves()


class RolloutBoundary(Exception):
    """Raised out of ``model.learn`` where a stop was requested: between an update and the
    next rollout, where the model, its optimizer, the envs and the RNGs are all in a
    state that a resumed run can take up exactly."""


def stop_at_rollout_boundary(stop):
    """An SB3 callback that raises :class:`RolloutBoundary` at the start of a rollout once
    ``stop.requested`` (:class:`~sls_agents.common.interrupts.StopRequest`) is set: the
    rollout before it and its update are finished, no step of the next is taken."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StopAtRolloutBoundary(BaseCallback):
        def _on_rollout_start(self):
            if stop.requested:
                raise RolloutBoundary

        def _on_step(self):
            return True

    return StopAtRolloutBoundary()
