"""StateVec: the previous state, fused with the neck features right before the detection head (StateYOLO).

The previous state arrives one-hot, v' in {0,1}^S (all zeros: no previous state). Each scale i has its own
learned matrix R_i (S x C_i), so r_i = v' R_i is a C_i-vector, broadcast over the feature map f_i (B, C_i, H, W):

* `add`: f + r
* `mul`: f * sigmoid(r)
* `mlp` (the method's choice): concat(f, r) -> 1x1 conv to C_i -> SiLU -> 1x1 conv to C_i, added to f. A 1x1
  conv is one hidden layer of a per-pixel MLP. The first conv over the concatenation is computed as
  W_f f + W_r r (the same linear map, split by input), so r is never broadcast into a full map: cheaper,
  and an ONNX graph without shape-dependent Expand nodes, which tract cannot simplify. The residual form
  (and the last conv starting at zero) makes the module start as the identity, which is exactly what a
  skipped sample sees, so both paths agree at the start of training.

During training each sample skips the module with probability `skip_prob` (its features pass unchanged),
so the detector stays usable when the previous state is wrong or missing. In eval mode nothing is skipped.
"""

from __future__ import annotations

import torch
from torch import nn

FUSIONS = ("mlp", "add", "mul")


class StateFusion(nn.Module):
    """One scale: r = v'R fused with a (B, C, H, W) feature map."""

    def __init__(self, num_states: int, channels: int, fusion: str):
        super().__init__()
        if fusion not in FUSIONS:
            raise ValueError(f"unknown fusion {fusion!r}; expected one of {', '.join(FUSIONS)}")
        self.fusion = fusion
        self.R = nn.Parameter(torch.empty(num_states, channels))
        # add starts as the identity; mul and mlp need r to carry signal from the first step.
        if fusion == "add":
            nn.init.zeros_(self.R)
        else:
            nn.init.normal_(self.R, std=0.02)
        if fusion == "mlp":
            self.hidden_f = nn.Conv2d(channels, channels, 1)  # W_f (and the hidden layer's bias)
            self.hidden_r = nn.Linear(channels, channels, bias=False)  # W_r
            self.act = nn.SiLU()
            self.out = nn.Conv2d(channels, channels, 1)
            nn.init.zeros_(self.out.weight)
            nn.init.zeros_(self.out.bias)

    def forward(self, f: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        r = (v.to(self.R.dtype) @ self.R).to(f.dtype)[:, :, None, None]  # (B, C, 1, 1)
        if self.fusion == "add":
            return f + r
        if self.fusion == "mul":
            return f * torch.sigmoid(r)
        hidden = self.hidden_f(f) + self.hidden_r(r[:, :, 0, 0])[:, :, None, None]
        return f + self.out(self.act(hidden))


class StateVec(nn.Module):
    """The fusion at every scale the head reads, with per-sample skipping while training."""

    def __init__(
        self, num_states: int, channels: list[int] | tuple[int, ...], fusion: str = "mlp", skip_prob: float = 0.5
    ):
        super().__init__()
        if not 0.0 <= skip_prob <= 1.0:
            raise ValueError(f"skip probability must be in [0, 1], got {skip_prob}")
        self.num_states = num_states
        self.fusion = fusion
        self.skip_prob = skip_prob
        self.scales = nn.ModuleList(StateFusion(num_states, c, fusion) for c in channels)

    def forward(self, feats: list[torch.Tensor], prev_state: torch.Tensor | None) -> list[torch.Tensor]:
        """`feats`: one (B, C_i, H_i, W_i) map per scale; `prev_state`: (B, S) one-hot, or None to skip all."""
        if prev_state is None:
            return list(feats)
        if prev_state.ndim != 2 or prev_state.shape[1] != self.num_states:
            raise ValueError(f"prev_state must be (batch, {self.num_states}), got {tuple(prev_state.shape)}")
        keep = None
        if self.training and self.skip_prob > 0:
            keep = torch.rand(prev_state.shape[0], device=prev_state.device) >= self.skip_prob
            keep = keep[:, None, None, None]
        out = []
        for f, fuse in zip(feats, self.scales):
            fused = fuse(f, prev_state)
            out.append(fused if keep is None else torch.where(keep, fused, f))
        return out
