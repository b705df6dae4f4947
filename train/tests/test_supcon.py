"""SupCon against a direct, per-anchor transcription of its formula."""

import math
import unittest

import torch
import torch.nn.functional as F

import asmc_train  # noqa: F401  (sets the offline environment before ultralytics loads)
from asmc_train.supcon import ProjectionHead, supcon_loss


def reference(z, labels, tau):
    """L = mean over anchors with positives of -1/|P(i)| sum_p log(exp(z_i.z_p/tau) / sum_{a != i} exp(z_i.z_a/tau))."""
    n = len(labels)
    terms = []
    for i in range(n):
        positives = [p for p in range(n) if p != i and labels[p] == labels[i]]
        if not positives:
            continue  # 1/|P(i)| is undefined: the anchor has no term
        denominator = sum(math.exp(float(z[i] @ z[a]) / tau) for a in range(n) if a != i)
        terms.append(
            -sum(math.log(math.exp(float(z[i] @ z[p]) / tau) / denominator) for p in positives) / len(positives)
        )
    return sum(terms) / len(terms) if terms else 0.0


class SupConTest(unittest.TestCase):
    def setUp(self):
        torch.manual_seed(0)

    def check(self, labels, tau=0.1, dim=5):
        z = F.normalize(torch.randn(len(labels), dim, dtype=torch.float64), dim=1)
        got = float(supcon_loss(z, torch.tensor(labels), tau))
        self.assertAlmostEqual(got, reference(z, labels, tau), places=5)
        return got

    def test_matches_formula(self):
        self.check([0, 0, 1, 1, 1, 2, 2, 0])
        self.check([3, 3, 3, 3], tau=0.5)
        self.check([0, 1, 0, 1, 0, 1], tau=0.07, dim=16)

    def test_singleton_class_is_left_out_as_anchor_but_stays_a_negative(self):
        labels = [0, 0, 1, 2, 2]  # class 1 has one sample
        got = self.check(labels)
        z = F.normalize(torch.randn(5, 4, dtype=torch.float64), dim=1)
        with_singleton = float(supcon_loss(z, torch.tensor(labels), 0.1))
        without = float(supcon_loss(z[[0, 1, 3, 4]], torch.tensor([0, 0, 2, 2]), 0.1))
        self.assertNotAlmostEqual(with_singleton, without, places=4)  # it is still in the denominators
        self.assertTrue(math.isfinite(got))

    def test_all_singletons_give_zero_with_a_gradient(self):
        z = F.normalize(torch.randn(4, 3), dim=1).requires_grad_()
        loss = supcon_loss(z, torch.tensor([0, 1, 2, 3]), 0.1)
        self.assertEqual(loss.item(), 0.0)
        loss.backward()
        self.assertTrue(torch.equal(z.grad, torch.zeros_like(z)))

    def test_large_logits_stay_finite(self):
        z = F.normalize(torch.randn(6, 3), dim=1)
        loss = supcon_loss(z, torch.tensor([0, 0, 1, 1, 2, 2]), 1e-3)
        self.assertTrue(torch.isfinite(loss))

    def test_pulls_same_class_together(self):
        z = torch.nn.Parameter(torch.randn(6, 8))
        labels = torch.tensor([0, 0, 0, 1, 1, 1])
        opt = torch.optim.SGD([z], lr=2.0)
        for _ in range(300):
            opt.zero_grad()
            supcon_loss(F.normalize(z, dim=1), labels, 0.1).backward()
            opt.step()
        n = F.normalize(z.detach(), dim=1)
        sim = n @ n.T
        same = labels[:, None] == labels[None, :]
        off_diagonal = ~torch.eye(6, dtype=torch.bool)
        self.assertGreater(float(sim[same & off_diagonal].min()), 0.5)
        self.assertLess(float(sim[~same].max()), 0.0)

    def test_projection_head(self):
        head = ProjectionHead(7)
        z = head(torch.randn(3, 7, 5, 4))
        self.assertEqual(tuple(z.shape), (3, 7))
        self.assertTrue(torch.allclose(z.norm(dim=1), torch.ones(3)))
        x = torch.randn(2, 7, 5, 4)
        manual = F.normalize(head.linear(x.amax(dim=(2, 3))), dim=1)
        self.assertTrue(torch.allclose(head(x), manual, atol=1e-6))


class SupConInTheDetectorTest(unittest.TestCase):
    def test_the_term_alone_is_nonzero_and_its_gradient_reaches_the_backbone(self):
        """The detector's SupCon term (as the training loss computes it), backpropagated alone.

        A batch of 8 seeded images of 4 states, two each: every anchor has a positive. With random features
        the loss is near log(7) = 1.95 (each anchor's positive among 7 others); it must be above 0.5. Its
        gradient must reach the first convolution of the backbone (layer 0) and the projection head with a
        magnitude well above rounding, and leave the Detect head (which reads layer 15's output but is not on
        the SupCon path) without one.
        """
        from ultralytics.cfg import get_cfg

        from asmc_train.model import StateDetectionModel, SupConDetectionLoss

        torch.manual_seed(0)
        model = StateDetectionModel("yolov8n.yaml", nc=4, verbose=False, num_states=4, supcon_weight=0.01)
        model.args = get_cfg()  # the loss gains, which the trainer sets
        model.train()
        states = torch.tensor([0, 0, 1, 1, 2, 2, 3, 3])
        batch = {
            "img": torch.rand(8, 3, 32, 32, generator=torch.Generator().manual_seed(0)),  # layer 15: 4x4
            "batch_idx": torch.arange(8, dtype=torch.float32),
            "cls": states.float()[:, None],
            "bboxes": torch.tensor([[0.5, 0.5, 0.4, 0.4]]).repeat(8, 1),
            "state": states,
        }
        total, items = model.loss(batch)
        self.assertIsInstance(model.criterion, SupConDetectionLoss)
        self.assertEqual(total.shape, (4,))  # box, cls, dfl, supcon
        sup = float(items["supcon"])
        self.assertGreater(sup, 0.5)
        self.assertAlmostEqual(total[3].item(), 0.01 * sup * 8, places=5)  # weight x SupCon x batch size
        model.zero_grad(set_to_none=True)
        total[3].backward()
        first_conv = model.model[0].conv.weight.grad
        self.assertIsNotNone(first_conv)
        self.assertGreater(float(first_conv.abs().max()), 1e-3)  # 0.21 when written
        self.assertGreater(float(model.supcon_head.linear.weight.grad.abs().max()), 1e-4)  # 0.0077
        head_grads = [p.grad for p in model.model[-1].parameters()]
        self.assertTrue(all(g is None or float(g.abs().max()) == 0.0 for g in head_grads))


if __name__ == "__main__":
    unittest.main()
