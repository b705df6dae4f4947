"""The detector: ultralytics' DetectionModel with the StateVec module and the SupCon projection head.

Both additions are subclass members, so checkpoints pickle them with the model and `model.load()` copies
their weights by name like any other layer. Nothing in ultralytics is patched.
"""

from __future__ import annotations

import torch
from ultralytics.nn.tasks import DetectionModel
from ultralytics.utils.loss import v8DetectionLoss

from .statevec import StateVec
from .supcon import ProjectionHead, supcon_loss

# The neck layer the method takes the contrastive features from: the P3/8 output of the neck, index 15 of
# both yolov9c.yaml (RepNCSPELAN4, 256 channels) and yolov8.yaml (C2f, 256 x width channels).
SUPCON_LAYER = 15


class StateDetectionModel(DetectionModel):
    """A YOLO detector whose head also sees the previous state (optional) and that trains a SupCon head (optional).

    `num_states`/`fusion`: StateVec over that many states with that fusion (`fusion=None`: no StateVec, an
    ordinary YOLO). `supcon_weight` > 0 adds the projection head on layer `supcon_layer` and the SupCon term.
    """

    def __init__(
        self,
        cfg,
        ch=3,
        nc=None,
        verbose=True,
        *,
        num_states: int = 0,
        fusion: str | None = None,
        skip_prob: float = 0.5,
        supcon_weight: float = 0.0,
        supcon_layer: int = SUPCON_LAYER,
        temperature: float = 0.1,
    ):
        super().__init__(cfg, ch=ch, nc=nc, verbose=verbose)
        head = self.model[-1]
        self.fusion = fusion
        self.num_states = num_states
        self.supcon_weight = supcon_weight
        self.supcon_layer = supcon_layer
        self.temperature = temperature
        self.statevec = None
        self.supcon_head = None
        if fusion is not None:
            if num_states < 1:
                raise ValueError("a state-aware model needs the number of states")
            channels = [seq[0].conv.in_channels for seq in head.cv2]
            self.statevec = StateVec(num_states, channels, fusion, skip_prob)
        if supcon_weight > 0:
            if not 0 <= supcon_layer < len(self.model) - 1:
                raise ValueError(f"SupCon layer {supcon_layer} is not a layer before the head")
            self.supcon_head = ProjectionHead(self._layer_channels(ch, supcon_layer))

    @property
    def state_aware(self) -> bool:
        return self.statevec is not None

    def _layer_channels(self, ch: int, index: int) -> int:
        was_training = self.training
        self.eval()
        with torch.no_grad():
            feature = self._run(torch.zeros(1, ch, 64, 64), capture=index)[1]
        self.train(was_training)
        return int(feature.shape[1])

    def predict(self, x, profile=False, augment=False, embed=None, prev_state=None):
        if augment:
            return self._predict_augment(x)
        return self._predict_once(x, profile, embed, prev_state)

    def _predict_once(self, x, profile=False, embed=None, prev_state=None):
        if embed:
            return super()._predict_once(x, profile, embed)  # embeddings of the plain network, as ultralytics'
        # getattr: DetectionModel.__init__ runs the network (to measure strides) before our attributes exist
        supcon = getattr(self, "supcon_head", None) is not None
        out, feature = self._run(
            x, prev_state=prev_state, profile=profile, capture=self.supcon_layer if supcon else None
        )
        if feature is not None:
            preds = out[1] if isinstance(out, tuple) else out
            if isinstance(preds, dict):
                preds["supcon_feat"] = feature
        return out

    def _run(self, x, prev_state=None, profile=False, capture=None):
        """One pass through the layers; StateVec right before the head; returns (output, layer `capture`'s output)."""
        y, dt, captured = [], [], None
        head = self.model[-1]
        statevec = getattr(self, "statevec", None)
        for m in self.model:
            if m.f != -1:
                x = y[m.f] if isinstance(m.f, int) else [x if j == -1 else y[j] for j in m.f]
            if m is head and statevec is not None:
                x = statevec(x, prev_state)
            if profile:
                self._profile_one_layer(m, x, dt)
            x = m(x)
            y.append(x if m.i in self.save else None)
            if m.i == capture:
                captured = x
        return x, captured

    def loss(self, batch, preds=None):
        if getattr(self, "criterion", None) is None:
            self.criterion = self.init_criterion()
        if preds is None:
            preds = self.predict(batch["img"], prev_state=batch.get("prev_state") if self.state_aware else None)
        return self.criterion(preds, batch)

    def init_criterion(self):
        if self.supcon_head is not None:
            return SupConDetectionLoss(self)
        return v8DetectionLoss(self)


class SupConDetectionLoss(v8DetectionLoss):
    """Box, class and DFL losses plus `supcon_weight` x SupCon over the images' state classes.

    Like the other terms it is scaled by the batch size (ultralytics' convention), so the weight relates
    to the box/cls/DFL gains exactly as in the method's L = w1 Lbox + w2 Lcls + w3 Ldfl + w4 Lsupcon.
    """

    def __init__(self, model: StateDetectionModel):
        super().__init__(model)
        self.head = model.supcon_head
        self.weight = model.supcon_weight
        self.temperature = model.temperature
        self.loss_names = (*self.loss_names, "supcon")

    def loss(self, preds, batch):
        det, items = super().loss(preds, batch)
        feature = preds.get("supcon_feat")
        states = batch.get("state")
        if feature is None or states is None:
            sup = det.new_zeros(())
        else:
            states = states.to(feature.device)
            known = states >= 0  # an image without a label has no state to contrast
            z = self.head(feature[known])
            sup = supcon_loss(z, states[known], self.temperature) if z.shape[0] > 1 else z.sum() * 0.0
        batch_size = preds["boxes"].shape[0]
        total = torch.cat((det, (self.weight * sup * batch_size).reshape(1).to(det.dtype)))
        items["supcon"] = sup.detach()
        return total, items
