"""StateVec: shapes for each fusion, the fusions' definitions, and the per-sample skip."""

import unittest

import torch
import torch.nn.functional as F

import asmc_train  # noqa: F401
from asmc_train.statevec import FUSIONS, StateVec

CHANNELS = (8, 16, 32)
SIZES = ((16, 16), (8, 8), (4, 4))


def feats(batch):
    return [torch.randn(batch, c, h, w) for c, (h, w) in zip(CHANNELS, SIZES)]


def one_hot(states, n=5):
    return F.one_hot(torch.tensor(states), n).float()


def randomise(module):
    with torch.no_grad():
        for p in module.parameters():
            p.normal_()


class StateVecTest(unittest.TestCase):
    def setUp(self):
        torch.manual_seed(0)

    def test_shapes_for_every_fusion(self):
        for fusion in FUSIONS:
            sv = StateVec(5, CHANNELS, fusion).eval()
            randomise(sv)
            x = feats(3)
            out = sv(x, one_hot([0, 2, 4]))
            self.assertEqual([o.shape for o in out], [f.shape for f in x], fusion)
            self.assertFalse(any(torch.allclose(o, f) for o, f in zip(out, x)), fusion)

    def test_fusion_definitions(self):
        x, v = feats(2), one_hot([1, 3])
        add = StateVec(5, CHANNELS, "add").eval()
        mul = StateVec(5, CHANNELS, "mul").eval()
        mlp = StateVec(5, CHANNELS, "mlp").eval()
        for m in (add, mul, mlp):
            randomise(m)
        for i, f in enumerate(x):
            r = (v @ add.scales[i].R)[:, :, None, None]
            self.assertTrue(torch.allclose(add(x, v)[i], f + r, atol=1e-5))
            r = (v @ mul.scales[i].R)[:, :, None, None]
            self.assertTrue(torch.allclose(mul(x, v)[i], f * torch.sigmoid(r), atol=1e-5))
            s = mlp.scales[i]
            r = (v @ s.R)[:, :, None, None].expand(-1, -1, *f.shape[2:])
            # one hidden layer over concat(f, r), as a 1x1 conv whose weight is [W_f | W_r]
            w = torch.cat((s.hidden_f.weight, s.hidden_r.weight[:, :, None, None]), 1)
            hidden = F.silu(F.conv2d(torch.cat((f, r), 1), w, s.hidden_f.bias))
            self.assertTrue(torch.allclose(mlp(x, v)[i], f + s.out(hidden), atol=1e-4))

    def test_identity_at_initialisation_for_add_and_mlp(self):
        x, v = feats(2), one_hot([0, 1])
        for fusion in ("add", "mlp"):
            out = StateVec(5, CHANNELS, fusion).eval()(x, v)
            self.assertTrue(all(torch.equal(o, f) for o, f in zip(out, x)), fusion)

    def test_no_previous_state_passes_through(self):
        sv = StateVec(5, CHANNELS, "mul").eval()
        x = feats(2)
        self.assertTrue(all(torch.equal(o, f) for o, f in zip(sv(x, None), x)))

    def test_skip_in_training_only_and_per_sample(self):
        for fusion in FUSIONS:
            always = StateVec(5, CHANNELS, fusion, skip_prob=1.0).train()
            randomise(always)
            x, v = feats(4), one_hot([0, 1, 2, 3])
            self.assertTrue(all(torch.equal(o, f) for o, f in zip(always(x, v), x)), fusion)
            always.eval()  # evaluation never skips
            self.assertFalse(torch.allclose(always(x, v)[0], x[0]), fusion)

        half = StateVec(5, CHANNELS, "add", skip_prob=0.5).train()
        randomise(half)
        x, v = feats(64), one_hot([i % 5 for i in range(64)])
        out = half(x, v)
        skipped = [all(torch.equal(o[b], f[b]) for o, f in zip(out, x)) for b in range(64)]
        self.assertTrue(10 < sum(skipped) < 54, sum(skipped))  # about half, decided per sample for all scales
        for b in range(64):
            if not skipped[b]:
                self.assertFalse(any(torch.equal(o[b], f[b]) for o, f in zip(out, x)))

    def test_rejects_wrong_state_width_and_bad_fusion(self):
        sv = StateVec(5, CHANNELS, "add")
        with self.assertRaises(ValueError):
            sv(feats(1), torch.zeros(1, 4))
        with self.assertRaises(ValueError):
            StateVec(5, CHANNELS, "concat")

    def test_gradients_reach_R(self):
        for fusion in FUSIONS:
            sv = StateVec(5, CHANNELS, fusion, skip_prob=0.0).train()
            if fusion == "mlp":
                torch.nn.init.normal_(sv.scales[0].out.weight)  # past the zero start
            sum(o.sum() for o in sv(feats(2), one_hot([1, 2]))).backward()
            self.assertGreater(float(sv.scales[0].R.grad.abs().sum()), 0.0, fusion)


if __name__ == "__main__":
    unittest.main()
