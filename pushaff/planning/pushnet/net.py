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
    @torch.no_grad()
    def score(self, f_cur: torch.Tensor, f_goal: torch.Tensor, actions: torch.Tensor,
              state: State | None = None) -> torch.Tensor:
        """Remaining error (N, 3) of N candidate actions (N, 4) from the one current
        feature f_cur (1, 128) towards f_goal (1, 128), all from memory `state`."""
        n = actions.shape[0]
        if self.memory:
            state = state or self.zero_state()
            state = (state[0].expand(-1, n, -1).contiguous(),
                     state[1].expand(-1, n, -1).contiguous())
        f_pred, _, _ = self._predict(f_cur.expand(n, -1)[:, None], actions[:, None], state)
        return self.error(f_pred[:, 0], f_goal)

    @torch.no_grad()
    def step(self, f_cur: torch.Tensor, action: torch.Tensor, state: State | None = None
             ) -> State | None:
        """The memory after the executed push `action` (1, 4) from feature f_cur (1, 128)."""
        if not self.memory:
            return None
        _, _, new = self._predict(f_cur[:, None], action[:, None], state or self.zero_state())
        return new
