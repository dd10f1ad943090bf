"""The Push-Net network (about 91 k parameters): a shared CNN for the current and goal
masks, an action embedding, an LSTM over the executed pushes (or, `memory=False`, a linear
layer: the no-memory ablation), heads for the next-state feature and the COM (`com=False`:
none, as in the authors' released no-memory net), and the per-axis remaining error
e = sigmoid(Linear(|f_pred - f(goal)|)) for (w, x, y).

Planning API (features computed once per step and shared by all candidates):
  f = net.features(images)                      (N, 1, H, W) -> (N, 128)
  e = net.score(f_cur, f_goal, actions, state)  state: the (h, c) of the executed pushes;
                                                never changed (a new tensor each call)
  state = net.step(f_cur, action, state)        advance the memory by one executed push
score and step share the candidates' common work: the image feature, the memory and the
linear layers up to the LSTM's gates fold into one affine map of the 4-vector action
(docs/guide/pushnet.md, "Planning step cost"); score_plain and step_plain run the training
graph per candidate, the reference they are tested against.
"""

from __future__ import annotations

import torch
from torch import nn

# an LSTM's (h, c) after the executed pushes
State = tuple[torch.Tensor, torch.Tensor]

FEAT = 128
HIDDEN = 80


class PushNet(nn.Module):
    def __init__(self, memory: bool = True, channels: tuple[int, ...] = (16, 16, 32, 32),
                 coords: bool = False, com: bool = True) -> None:
        super().__init__()
        # coords: two more input channels, the pixel's normalised row and column
        # (CoordConv), so that the max-pooled features carry the mask's extent, i.e. its
        # position (docs/guide/pushnet.md: a departure from Push-Net's one-channel input)
        self.coords = bool(coords)
        layers, c_in = [], 3 if self.coords else 1
        for c in channels:  # 106 x 128 -> 2 x 2 x 32
            # max-pool before ReLU: the same function as ReLU -> pool (both monotone),
            # with the ReLU on a ninth of the pixels (the training's largest cost)
            layers += [nn.Conv2d(c_in, c, 3, padding=2), nn.MaxPool2d(3), nn.ReLU()]
            c_in = c
        # channels-last weights and inputs: the CPU convolutions run about twice as fast
        self.cnn = nn.Sequential(*layers, nn.Flatten()).to(memory_format=torch.channels_last)
        self.memory = memory
        self.act = nn.Linear(4, 20)
        if memory:
            self.fuse = nn.Linear(FEAT + 20, HIDDEN)
            self.lstm = nn.LSTM(HIDDEN, HIDDEN, batch_first=True)
            self.next = nn.Linear(HIDDEN, FEAT)
        else:
            self.direct = nn.Linear(FEAT + 20, FEAT)
        self.com = nn.Linear(HIDDEN if memory else FEAT, 2) if com else None
        self.err = nn.Linear(FEAT, 3)

    # ---- pieces --------------------------------------------------------------------
    def features(self, images: torch.Tensor) -> torch.Tensor:
        x = images.float()
        if self.coords:
            x = torch.cat([x, self._grid(x)], 1)
        return self.cnn(x.contiguous(memory_format=torch.channels_last))

    def _grid(self, x: torch.Tensor) -> torch.Tensor:
        n, _, h, w = x.shape
        r = torch.linspace(-1, 1, h, dtype=x.dtype).view(1, 1, h, 1).expand(n, 1, h, w)
        c = torch.linspace(-1, 1, w, dtype=x.dtype).view(1, 1, 1, w).expand(n, 1, h, w)
        return torch.cat([r, c], 1)

    def zero_state(self, batch: int = 1) -> State:
        z = torch.zeros(1, batch, HIDDEN)
        return (z, z.clone())

    def _predict(self, f_cur: torch.Tensor, actions: torch.Tensor, state: State | None
                 ) -> tuple[torch.Tensor, torch.Tensor | None, State | None]:
        """f_cur (B, T, 128), actions (B, T, 4) -> (f_pred, com or None, new state)."""
        x = torch.cat([f_cur, self.act(actions)], -1)
        if not self.memory:
            f = self.direct(x)
            return f, self._com(f), state
        out, new = self.lstm(self.fuse(x), state)
        return self.next(out), self._com(out), new

    def _com(self, h: torch.Tensor) -> torch.Tensor | None:
        return None if self.com is None else torch.sigmoid(self.com(h))

    def error(self, f_pred: torch.Tensor, f_goal: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.err((f_pred - f_goal).abs()))

    # ---- training: whole sequences ------------------------------------------------
    def forward(self, cur: torch.Tensor, goal: torch.Tensor, actions: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
        """cur, goal (B, T, 1, H, W), actions (B, T, 4) -> (e (B, T, 3), com (B, T, 2),
        f_pred (B, T, 128)); the memory starts at zero for every sequence."""
        b, t = actions.shape[:2]
        fc = self.features(cur.flatten(0, 1)).view(b, t, FEAT)
        fg = self.features(goal.flatten(0, 1)).view(b, t, FEAT)
        state = self.zero_state(b) if self.memory else None
        f_pred, com, _ = self._predict(fc, actions, state)
        return self.error(f_pred, fg), com, f_pred

    # ---- planning ------------------------------------------------------------------
    @torch.inference_mode()
    def score(self, f_cur: torch.Tensor, f_goal: torch.Tensor, actions: torch.Tensor,
              state: State | None = None) -> torch.Tensor:
        """Remaining error (N, 3) of N candidate actions (N, 4) from the one current
        feature f_cur (1, 128) towards f_goal (1, 128), all from memory `state`: the
        function of `score_plain`, with the work the candidates share done once."""
        f_pred = self._next_features(f_cur, actions, state)
        return torch.sigmoid(torch.addmm(self.err.bias, (f_pred - f_goal).abs_(),
                                         self.err.weight.t()))

    @torch.inference_mode()
    def score_plain(self, f_cur: torch.Tensor, f_goal: torch.Tensor, actions: torch.Tensor,
                    state: State | None = None) -> torch.Tensor:
        """`score` as the training graph computes it, each candidate through every layer
        (the reference `score` is tested against)."""
        n = actions.shape[0]
        if self.memory:
            state = state or self.zero_state()
            state = (state[0].expand(-1, n, -1).contiguous(),
                     state[1].expand(-1, n, -1).contiguous())
        f_pred, _, _ = self._predict(f_cur.expand(n, -1)[:, None], actions[:, None], state)
        return self.error(f_pred[:, 0], f_goal)

    def _affine(self, f_cur: torch.Tensor, state: State | None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """(b (1, G), m (4, G)), float64, with the pre-activation of the layer after the
        action embedding = b + a @ m for every action a: the embedding, the fusing layer and
        the LSTM's input weights are all linear in a, and the image feature and the memory
        are the same for every candidate. G: the LSTM's 4 x 80 gates, or with no memory the
        next feature's 128."""
        w_img, w_hh, const, m = self._folded()
        b = f_cur.to(torch.float64) @ w_img + const
        if self.memory:
            b = b + state[0].reshape(1, HIDDEN).to(torch.float64) @ w_hh
        return b, m

    def _folded(self) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """The weights of `_affine` (float64, transposed): the image feature's (128, G), the
        memory's (80, G) or None, the constant (1, G) and the action's (4, G); computed
        again whenever a parameter changes (training, load_state_dict)."""
        mods = (self.act, self.fuse, self.lstm) if self.memory else (self.act, self.direct)
        key = tuple((p.data_ptr(), p._version) for m in mods for p in m._parameters.values())
        if getattr(self, "_fold_key", None) != key:
            self._fold = self._fold_weights()
            self._fold_key = key
        return self._fold

    def _fold_weights(self) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor,
                                     torch.Tensor]:
        d = torch.float64
        with torch.no_grad():
            wa, ba = self.act.weight.to(d), self.act.bias.to(d)
            lin = self.fuse if self.memory else self.direct
            w_img, w_act = lin.weight.to(d)[:, :FEAT], lin.weight.to(d)[:, FEAT:]
            const, m = w_act @ ba + lin.bias.to(d), w_act @ wa
            if not self.memory:
                return w_img.t().contiguous(), None, const[None], m.t().contiguous()
            lstm = self.lstm
            w_ih = lstm.weight_ih_l0.to(d)
            w_img, m = w_ih @ w_img, w_ih @ m
            const = w_ih @ const + lstm.bias_ih_l0.to(d) + lstm.bias_hh_l0.to(d)
            return (w_img.t().contiguous(), lstm.weight_hh_l0.to(d).t().contiguous(),
                    const[None], m.t().contiguous())

    def _next_features(self, f_cur: torch.Tensor, actions: torch.Tensor,
                       state: State | None) -> torch.Tensor:
        """The predicted next feature (N, 128) of each candidate."""
        if not self.memory:
            b, m = self._affine(f_cur, None)
            return torch.addmm(b.float(), actions, m.float())
        h, _ = self._cell(f_cur, actions, state or self.zero_state())
        return torch.addmm(self.next.bias, h.t(), self.next.weight.t())

    def _cell(self, f_cur: torch.Tensor, actions: torch.Tensor, state: State
              ) -> tuple[torch.Tensor, torch.Tensor]:
        """(h, c), each (80, N): the LSTM's one step from the shared memory for each action
        written out (gates i, f, g, o; c = f c0 + i g; h = o tanh c), with
        tanh(x) = 2 sigmoid(2x) - 1 (one sigmoid call over all the gates; torch's tanh
        costs about three of its sigmoids)."""
        b, m = self._affine(f_cur, state)
        b, m = b.float(), m.float()
        g_rows = slice(2 * HIDDEN, 3 * HIDDEN)
        b[:, g_rows] *= 2  # doubling is exact in floating point
        m[:, g_rows] *= 2
        # gates as rows (G, N): each gate's block contiguous for the element-wise functions
        s = torch.addmm(b.t(), m.t(), actions.t()).sigmoid_()
        i, f, g, o = s.chunk(4, 0)
        c = g.mul_(2).sub_(1).mul_(i)
        if state[1].any():
            c.add_(f.mul_(state[1].reshape(HIDDEN, 1)))
        h = c.mul(2).sigmoid_().mul_(2).sub_(1).mul_(o)
        return h, c

    @torch.inference_mode()
    def step(self, f_cur: torch.Tensor, action: torch.Tensor, state: State | None = None
             ) -> State | None:
        """The memory after the executed push `action` (1, 4) from feature f_cur (1, 128)."""
        if not self.memory:
            return None
        h, c = self._cell(f_cur, action, state or self.zero_state())
        return (h.t().reshape(1, 1, HIDDEN).contiguous(), c.t().reshape(1, 1, HIDDEN).contiguous())

    @torch.inference_mode()
    def step_plain(self, f_cur: torch.Tensor, action: torch.Tensor,
                   state: State | None = None) -> State | None:
        """`step` through the training graph's LSTM (the reference `step` is tested
        against)."""
        if not self.memory:
            return None
        _, _, new = self._predict(f_cur[:, None], action[:, None], state or self.zero_state())
        return new
