"""Supervised contrastive loss (Khosla et al. 2020, the form Tian et al. use) and its projection head.

For a batch of L2-normalised projections z_1..z_N with labels y_1..y_N and temperature tau:

    L = 1/|I+| sum_{i in I+} -1/|P(i)| sum_{p in P(i)} log( exp(z_i.z_p/tau) / sum_{a in A(i)} exp(z_i.z_a/tau) )

with A(i) = every sample but i, P(i) = the samples of A(i) with y_i's label, and I+ the anchors with at
least one positive. An anchor whose class has no other sample in the batch has no term in the formula
(1/|P(i)| is undefined), so it is left out, both from the sum and from the mean; it still serves as a
negative of the others. A batch where no anchor has a positive gives 0 (with a gradient of zeros).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def supcon_loss(z: torch.Tensor, labels: torch.Tensor, temperature: float = 0.1) -> torch.Tensor:
    """`z`: (N, D) L2-normalised projections; `labels`: (N,) integer classes. Returns a scalar."""
    if z.ndim != 2 or labels.shape != (z.shape[0],):
        raise ValueError(f"expected z (N, D) and labels (N,), got {tuple(z.shape)} and {tuple(labels.shape)}")
    n = z.shape[0]
    z = z.float()
    logits = z @ z.T / temperature
    self_mask = torch.eye(n, dtype=torch.bool, device=z.device)
    # Subtracting each row's maximum leaves the log-ratio unchanged and keeps exp() finite.
    logits = logits - logits.masked_fill(self_mask, float("-inf")).max(1, keepdim=True).values.detach()
    log_denominator = torch.logsumexp(logits.masked_fill(self_mask, float("-inf")), 1, keepdim=True)
    log_prob = logits - log_denominator
    positives = (labels[:, None] == labels[None, :]) & ~self_mask
    n_pos = positives.sum(1)
    anchors = n_pos > 0
    if not anchors.any():
        return z.sum() * 0.0
    mean_log_prob_pos = (log_prob * positives).sum(1)[anchors] / n_pos[anchors]
    return -mean_log_prob_pos.mean()


class ProjectionHead(nn.Module):
    """Adaptive max-pool to 1x1, a linear layer of the same width, L2 normalisation."""

    def __init__(self, channels: int):
        super().__init__()
        self.linear = nn.Linear(channels, channels)

    def forward(self, feature_map: torch.Tensor) -> torch.Tensor:
        pooled = F.adaptive_max_pool2d(feature_map, 1).flatten(1)
        return F.normalize(self.linear(pooled.to(self.linear.weight.dtype)), dim=1)
