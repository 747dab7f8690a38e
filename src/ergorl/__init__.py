"""ErgoRL: physics-constrained, individualised RL for ergonomic task-motion correction."""

__version__ = "0.1.0"
