"""What every room of the agents package shares: the agents' protocol and names, the
seeds of each stage, episode rollouts, atomic writes, Ray's session and the checks the
commands make of their arguments."""
