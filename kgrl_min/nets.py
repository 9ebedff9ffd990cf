"""Networks of App. B.3 (MiniGrid): a 3-layer conv encoder and 64-unit tanh heads; SAC's
twin Q critics (Fetch, App. B), the input normaliser they and the Fetch actors read, and
the matrix product those networks use; the optimiser and the divergence check both
trainers use."""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

HIDDEN = 64


class Diverged(ArithmeticError):
    """Training produced a non-finite loss or weight; the trainers stop (exit status 1)."""


def divergence(losses: dict, weights) -> str | None:
    """What is not finite among ``losses`` (name -> float) and ``weights`` ((name, tensor)
    pairs), or None. One reduction per tensor: cheap next to an update."""
    bad = [f"{k} {v}" for k, v in losses.items() if not math.isfinite(v)]
    if bad:
        return "non-finite loss (" + ", ".join(bad) + ")"
    for name, w in weights:
        if not bool(torch.isfinite(w).all()):
            return f"non-finite weight {name}"
    return None


def adam(params, lr: float, eps: float = 1e-8) -> torch.optim.Adam:
    """Adam on torch's fused CPU kernel: one pass over all tensors, and its square root is
    the exact IEEE one. The default (foreach) Adam takes the root through MKL's vector math,
    which on some CPUs starts from an approximate instruction whose bits differ by CPU
    vendor (``kgrl_min.numerics``)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, eps=eps, fused=True)
    except (RuntimeError, TypeError):  # a build without the fused CPU kernel
        return torch.optim.Adam(params, lr=lr, eps=eps, foreach=True)


def adam_again(old: torch.optim.Adam, params) -> torch.optim.Adam:
    """A new Adam over ``params`` with ``old``'s settings, each parameter that ``old``
    already had keeping its moments and step count bit for bit, a new one starting
    fresh: what a knowledge set that changes within a run needs (the old optimiser
    still holds a removed key's state, and has none for an added one)."""
    params = list(params)
    settings = {k: v for k, v in old.param_groups[0].items() if k != "params"}
    new = type(old)(params, **settings)
    for p in params:
        if p in old.state:
            new.state[p] = old.state[p]
    return new


def init_linear(layer: nn.Linear) -> nn.Linear:
    """Unit-norm rows and zero bias, as in rl-starter-files (the paper's PPO code base):
    every pre-activation starts with the same scale whatever the fan-in."""
    with torch.no_grad():
        layer.weight.normal_(0.0, 1.0)
        layer.weight.div_(layer.weight.norm(dim=1, keepdim=True))
        layer.bias.zero_()
    return layer


def linear(n_in: int, n_out: int) -> nn.Linear:
    return init_linear(nn.Linear(n_in, n_out))


def mlp_head(n_in: int, n_out: int, hidden: int = HIDDEN) -> nn.Sequential:
    """One hidden layer of ``hidden`` tanh units (the actor/critic of App. B.3)."""
    return nn.Sequential(linear(n_in, hidden), nn.Tanh(), linear(hidden, n_out))


class MiniGridEncoder(nn.Module):
    """(B, n, n, 3) uint8 view -> (B, 64) embedding, for a 7x7 or a 5x5 view.

    Conv 2x2 (3->16), ReLU, max-pool 2x2, conv 2x2 (16->32), ReLU, conv 2x2 (32->64), ReLU:
    7 -> 6 -> 3 -> 2 -> 1 cells. The raw (object, colour, state) codes are fed as floats.
    A 5x5 view (App. B.2.1) would end with no cell at all (5 -> 4 -> 2 -> 1 -> 0; the
    same happens in rl-starter-files' formula), so there the pool moves one cell at a
    time: 5 -> 4 -> 3 -> 2 -> 1. The layers and their weights are the same for both sizes (a
    convolution's weights do not depend on the input's size), and every output feature
    still sees the whole view.
    """

    out_dim = 64

    def __init__(self):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(3, 16, 2), nn.ReLU(), nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 2), nn.ReLU(),
            nn.Conv2d(32, 64, 2), nn.ReLU(),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.permute(0, 3, 1, 2).float()
        if x.shape[-2:] == (7, 7):
            return self.conv(x).flatten(1)
        if x.shape[-2:] != (5, 5):
            raise ValueError(f"MiniGridEncoder reads 7x7 or 5x5 views, got "
                             f"{tuple(obs.shape[1:3])}")
        conv1, relu, _, conv2, relu2, conv3, relu3 = self.conv
        x = nn.functional.max_pool2d(relu(conv1(x)), 2, stride=1)
        return relu3(conv3(relu2(conv2(x)))).flatten(1)


# --- SAC's matrix products through numpy's BLAS ------------------------------------------
# Under the portable pins (kgrl_min.numerics) torch's float32 products run MKL's
# vendor-neutral path, about a third of this core's speed (benchmarks/fetch_flops.py);
# SAC's updates are nearly all products. numpy's OpenBLAS, pinned to its Haswell (AVX2)
# kernels, gives the same bits on every x86-64 CPU with AVX2 at close to the core's
# speed. So the Fetch networks (critics and actors) multiply through numpy; everything
# else stays in torch. The MiniGrid networks are small convolutions and keep torch's.
class _BlasMatmul(torch.autograd.Function):
    """``x @ w`` (batched over leading axes) by ``np.matmul``; gradients the same way."""

    @staticmethod
    def forward(ctx, x, w):
        ctx.save_for_backward(x, w)
        with np.errstate(all="ignore"):  # inf and nan pass on silently, as in torch:
            # the trainers' divergence check names them
            return torch.from_numpy(np.matmul(x.detach().numpy(), w.detach().numpy()))

    @staticmethod
    def backward(ctx, grad):
        x, w = ctx.saved_tensors
        g = grad.detach().numpy()
        gx = gw = None
        with np.errstate(all="ignore"):
            if ctx.needs_input_grad[0]:
                gx = torch.from_numpy(
                    np.matmul(g, np.swapaxes(w.detach().numpy(), -1, -2)))
            if ctx.needs_input_grad[1]:
                gw = torch.from_numpy(
                    np.matmul(np.swapaxes(x.detach().numpy(), -1, -2), g))
                if gw.dim() > w.dim():  # x had leading (batch) axes w broadcast over
                    gw = gw.sum(tuple(range(gw.dim() - w.dim())))
        return gx, gw


def blas_matmul(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """``x @ w`` for float32 CPU tensors, computed by numpy's BLAS (see above)."""
    return _BlasMatmul.apply(x, w)


class BlasLinear(nn.Linear):
    """``nn.Linear`` (same parameters, init and state dict) multiplying by numpy's BLAS."""

    def forward(self, x):
        return blas_matmul(x, self.weight.t()) + self.bias


class InputNorm(nn.Module):
    """The normalisation of :mod:`kgrl_min.normalizer` as part of a network, so that a
    saved agent carries its statistics and reads raw observations.

    Buffers: the running sums in float64 (``count``, ``sum``, ``sumsq``: a resumed or
    transferred run continues them exactly) and the ``mean`` and ``std`` derived from
    them in float32. Before the first :meth:`set_stats` it passes ``x`` through (mean
    0, std 1), clipped as always.
    """

    def __init__(self, size: int, raw_clip: float = 200.0, norm_clip: float = 5.0):
        super().__init__()
        self.raw_clip, self.norm_clip = raw_clip, norm_clip
        self.register_buffer("count", torch.zeros(1, dtype=torch.float64))
        self.register_buffer("sum", torch.zeros(size, dtype=torch.float64))
        self.register_buffer("sumsq", torch.zeros(size, dtype=torch.float64))
        self.register_buffer("mean", torch.zeros(size))
        self.register_buffer("std", torch.ones(size))

    @torch.no_grad()
    def set_stats(self, normalizer) -> None:
        """Copy a :class:`kgrl_min.normalizer.RunningNormalizer`'s statistics."""
        state = normalizer.state()
        for name in ("count", "sum", "sumsq"):
            getattr(self, name).copy_(torch.from_numpy(state[name]))
        if normalizer.count > 0:
            self.mean.copy_(torch.from_numpy(normalizer.mean))
            self.std.copy_(torch.from_numpy(normalizer.std))

    def stats(self) -> dict:
        """The running sums as numpy arrays (what ``RunningNormalizer.load_state`` reads)."""
        return {k: getattr(self, k).numpy().copy() for k in ("count", "sum", "sumsq")}

    def forward(self, x):
        x = x.clamp(-self.raw_clip, self.raw_clip)
        return ((x - self.mean) / self.std).clamp_(-self.norm_clip, self.norm_clip)


class TwinQ(nn.Module):
    """``n`` Q networks (3 x hidden ReLU MLPs on ``[s, a]``) evaluated as one batched network.

    Layer ``l`` holds weights ``(n, d_in, d_out)``; a forward is one batched product per
    layer (:func:`blas_matmul`) instead of ``n`` separate ones. Init as ``nn.Linear``: U(-1/sqrt(d_in), 1/sqrt(d_in)).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden=(512, 512, 512), n: int = 2,
                 normalize: bool = False):
        super().__init__()
        #: with ``normalize`` the observation part of ``[s, a]`` is normalised first
        self.obs_norm = InputNorm(obs_dim) if normalize else None
        dims = [obs_dim + act_dim, *hidden, 1]
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for d_in, d_out in zip(dims[:-1], dims[1:]):
            bound = 1.0 / math.sqrt(d_in)
            self.weights.append(
                nn.Parameter(torch.empty(n, d_in, d_out).uniform_(-bound, bound))
            )
            self.biases.append(
                nn.Parameter(torch.empty(n, 1, d_out).uniform_(-bound, bound))
            )

    def forward(self, obs, act, detach_params: bool = False):
        """Q values ``(n, B)``; ``detach_params``: gradients reach the inputs, not the weights."""
        if self.obs_norm is not None:
            obs = self.obs_norm(obs)
        h = torch.cat([obs, act], dim=-1).expand(len(self.weights[0]), -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            if detach_params:
                w, b = w.detach(), b.detach()
            h = blas_matmul(h, w) + b
            if i < last:
                h = h.relu_()  # in place: the bias add's backward does not need its output
        return h.squeeze(-1)
