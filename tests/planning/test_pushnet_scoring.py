"""Push-Net's planning-step scoring (PushNet.score / step, the shared work folded into one
affine map of the action) against the training graph run per candidate (score_plain /
step_plain)."""

import numpy as np
import pytest
import torch

from pushaff.dynamics.affordance import State
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.planner import PushNetConfig, PushNetPlanner, load_net
from pushaff.planning.pushnet.sampler import sample_pushes

REL = 1e-5  # float32 rounding of the two orders of the same sums


def rel_err(got: torch.Tensor, want: torch.Tensor) -> float:
    return float(((got - want).abs() / want.abs()).max())


def inputs(net: PushNet, n: int, seed: int):
    """Features of two random masks and n random actions."""
    g = torch.Generator().manual_seed(seed)
    img = (torch.rand(2, 1, images.H, images.W, generator=g) > 0.7).float()
    return net.features(img), torch.rand(n, 4, generator=g)


@pytest.mark.parametrize("memory", [True, False])
@pytest.mark.parametrize("seed", [0, 1])
def test_score_equals_the_per_candidate_graph(memory, seed):
    torch.manual_seed(seed)
    net = PushNet(memory=memory, com=memory).eval()
    f, a = inputs(net, 300, seed)
    states = [None]
    if memory:  # a memory of two executed pushes: h and c both non-zero
        s = net.step_plain(f[:1], a[:1])
        states.append(net.step_plain(f[1:], a[1:2], s))
    for state in states:
        fast, plain = net.score(f[:1], f[1:], a, state), net.score_plain(f[:1], f[1:], a, state)
        assert fast.shape == plain.shape == (300, 3)
        assert rel_err(fast, plain) < REL
        assert int(fast.sum(1).argmin()) == int(plain.sum(1).argmin())


def test_step_equals_the_lstm():
    torch.manual_seed(2)
    net = PushNet().eval()
    f, a = inputs(net, 3, 2)
    fast = plain = None
    for k in range(3):  # the memory carried over three pushes
        fast = net.step(f[k % 2:k % 2 + 1], a[k:k + 1], fast)
        plain = net.step_plain(f[k % 2:k % 2 + 1], a[k:k + 1], plain)
        for x, y in zip(fast, plain):
            assert x.shape == y.shape == (1, 1, 80)
            assert torch.allclose(x, y, rtol=REL, atol=1e-6)
    assert PushNet(memory=False).eval().step(f[:1], a[:1]) is None


def test_score_follows_changed_weights():
    """The folded weights are rebuilt when a parameter changes (training, loading)."""
    torch.manual_seed(3)
    net = PushNet().eval()
    f, a = inputs(net, 50, 3)
    before = net.score(f[:1], f[1:], a)
    other = PushNet().eval()
    net.load_state_dict(other.state_dict())
    after = net.score(f[:1], f[1:], a)
    assert rel_err(after, net.score_plain(f[:1], f[1:], a)) < REL
    assert not torch.allclose(before, after)
    with torch.no_grad():
        net.lstm.weight_ih_l0.mul_(1.5)
    assert rel_err(net.score(f[:1], f[1:], a), net.score_plain(f[:1], f[1:], a)) < REL


def test_committed_net_same_best_push_on_a_test_object(test_shapes):
    net = load_net()
    shape = test_shapes["butter"]
    p = PushNetPlanner(shape, net, PushNetConfig(), np.random.default_rng(0))
    mask, _ = p.current_mask(State(np.zeros(3), shape.centroid, 0.05, 0.3))
    goal = images.goal_image(mask, 0.17, np.array([0.05, 0.0]))
    starts, ends = sample_pushes(mask, 1000, p.rng)
    f = p._features(mask, goal)
    a = torch.from_numpy(images.action_vector(starts, ends))
    fast, plain = net.score(f[:1], f[1:], a), net.score_plain(f[:1], f[1:], a)
    assert rel_err(fast, plain) < REL
    assert int(fast.sum(1).argmin()) == int(plain.sum(1).argmin())
