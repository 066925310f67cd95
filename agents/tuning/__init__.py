"""Tuning: the baselines' parameters re-tuned into the tuned files (all of them, or the
PID's alone with ``sls-tune-pid``), and ``sls-tune``'s hyperparameter search for a
learned agent with Ray Tune and Optuna."""
