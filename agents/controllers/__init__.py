"""The non-learned controllers and how each is tuned: constant power (the best fixed one),
feedforward on the beam's speed, PID, an open-loop schedule found by the cross-entropy
method, and model-predictive control on the engine's own linear thermal model; the
tuned files their parameters ship in, and the registry that builds each by name."""
