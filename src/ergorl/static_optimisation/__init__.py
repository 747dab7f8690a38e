"""Static ergonomic optimisation (SO): lower-risk static postures per clip, the SO baseline and the policies' warm start."""
