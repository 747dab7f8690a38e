"""The static optimisation's offsets as actions of the correction env: the SO baseline's policy.

:class:`StaticOffsetPolicy` plays, in every slot of a :class:`~ergorl.rl.env.CorrectionBatch`,
the static optimisation's offset of the slot's clip at the frame the step targets
(:mod:`ergorl.static_optimisation`): the SO row of Table 1 (static optimisation + the same
tracking controller) and the targets of the policies' warm start (:mod:`ergorl.rl.warm_start`).

The env low-pass filters residuals (``rl.env.residual_filter`` f: applied = f previous + (1 - f)
new). The policy inverts the filter, new = (desired - f previous) / (1 - f), so that the applied
residual equals the offset wherever that stays inside the bounds (``u`` is clipped to the action
box), and returns ``u = artanh(new / bound)``: the static optimisation is tracked as it is,
without the filter's lag. That ``u`` is a function of what the policy observes (the reference
frame through the snippet and time, and the previous residual), so a policy can imitate it, but
it is a steep one (x 1 / (1 - f) = 5 in the previous residual): a cloned policy's small errors
are amplified in closed loop (measured: the clone of it executed 0.06 rad of residual for SO's
0.036, success 0.81 against SO's 0.91). ``invert_filter=False`` plays u = artanh(offset / bound)
instead, which the filter delays by f / (1 - f) = 4 steps (0.13 s) but which is a smooth function
of the state: the warm start's targets (:mod:`ergorl.rl.warm_start`).
"""

from __future__ import annotations

import numpy as np

from ergorl.rl.env import CorrectionBatch
from ergorl.sim.tables import JOINT_NAMES
from ergorl.static_optimisation.files import StaticOffsets


class StaticOffsetPolicy:
    """u of the static optimisation's offsets for every slot of ``batch`` (module docstring)."""

    def __init__(self, batch: CorrectionBatch, offsets: StaticOffsets, invert_filter: bool = True) -> None:
        offsets.check(tuple(JOINT_NAMES), batch.bounds)
        self.batch, self.offsets, self.invert_filter = batch, offsets, invert_filter
        self._limit = np.tanh(batch.settings.action_clip)

    def desired(self) -> np.ndarray:
        """The offsets (n, 28) at the frame each slot's next step targets."""
        batch = self.batch
        out = np.zeros((batch.n, len(JOINT_NAMES)))
        for i, (episode, cursor) in enumerate(zip(batch.episodes, batch.cursor)):
            if episode is None:
                continue
            table = self.offsets.of(episode.clip_id)
            out[i] = table[min(int(cursor) + 1, len(table) - 1)]
        return out

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        batch = self.batch
        f = batch.settings.residual_filter if self.invert_filter else 0.0
        desired = self.desired()
        new = (desired - f * batch.residual) / (1.0 - f) if f else desired
        u = np.arctanh(np.clip(new / batch.bounds, -self._limit, self._limit))
        return u.astype(np.float32)
