"""The networks of every learner (DESIGN §6, Table 2) and the Polyak update (Eq. 25).

- ``mlp``: the 2x128 ReLU MLP of Table 2 (Q-networks, PPO's policy and value);
- ``MultiHeadActor``: shared 2x128 ReLU backbone -> one head per behaviour -> softmax role
  weights -> ``a = Σ_k w_k F_k`` with the forces read from the observation itself (paper
  Eq. 15-20; by default the paper's three heads, α F_goal + β F_coh + γ F_sep). Gradients
  reach the backbone and the heads through the weights; the forces are inputs, not
  parameters. An optional logit bound ``b`` squashes the logits to ``b tanh(z / b)`` first
  (DESIGN §6), so no weight can take the whole mix;
- ``PlainActor``: the standard DDPG actor, a 2x128 ReLU MLP with a tanh 2-D output;
- ``CentralCritic``: ``Q(s, o_i, a_i)``, global state + own observation + own action (CTDE,
  Eq. 22-23), shared across pursuers;
- ``MLPPass``: the hand-written forward and backward of those ReLU MLPs for DDPG's update
  (no autograd graph), with each actor's output layer (``output`` / ``output_grad``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ...config import EXTRA_FORCES
from ...observe import OBS_LAYOUT, observation_layout

_FORCES = OBS_LAYOUT["forces"]

HEADS = ("goal", "coh", "sep", "flank", "search", "hold", "sep_p", "herd")
"""Behaviour heads of the Multi-Head actor and the force each mixes (DESIGN §3.1): F_goal,
F_coh, F_sep (paper Eq. 9-14), F_flank, F_search, F_hold = 0, F_sep^P and F_herd."""
PAPER_HEADS = ("goal", "coh", "sep")
"""The paper's three heads (α, β, γ), the default."""


def head_forces(heads: Sequence[str]) -> tuple[str, ...]:
    """The extra observation forces (``config.EXTRA_FORCES``) that ``heads`` read."""
    return tuple(f for f in EXTRA_FORCES if f in heads)


def hidden_layers(in_dim: int, hidden: Sequence[int]) -> list[nn.Module]:
    """``Linear -> ReLU`` per hidden width."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    return layers


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = (128, 128),
        out_activation: type[nn.Module] | None = None) -> nn.Sequential:
    """``in -> hidden... (ReLU) -> out`` with an optional output activation."""
    layers = [*hidden_layers(in_dim, hidden), nn.Linear(hidden[-1] if hidden else in_dim,
                                                        out_dim)]
    if out_activation is not None:
        layers.append(out_activation())
    return nn.Sequential(*layers)


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Eq. 25: ``θ' <- τ θ + (1 - τ) θ'`` (one fused lerp over all parameters)."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError(f"polyak_update: {len(targets)} target vs {len(sources)} source "
                         f"parameters")
    # θ' + τ (θ - θ') is Eq. 25 rearranged; one call instead of two ops per tensor.
    torch._foreach_lerp_(targets, sources, tau)


def flat_views(params: Sequence[torch.Tensor], flat: torch.Tensor) -> list[torch.Tensor]:
    """Views of ``flat`` shaped as ``params``, one after the other in their order (the
    layout of ``flatten_parameters``)."""
    views, offset = [], 0
    for p in params:
        views.append(flat[offset:offset + p.numel()].view_as(p))
        offset += p.numel()
    return views


@torch.no_grad()
def flatten_parameters(module: nn.Module) -> torch.Tensor:
    """Move ``module``'s parameters into one contiguous tensor, returned; each parameter
    stays the same object, its data now a view of it (in-place updates and
    ``load_state_dict`` keep the views). One flat tensor lets Adam and Eq. 25 run as one
    kernel call each instead of one per tensor."""
    params = list(module.parameters())
    flat = torch.cat([p.detach().reshape(-1) for p in params])
    for p, view in zip(params, flat_views(params, flat), strict=True):
        p.data = view
    return flat


def observed_forces(obs: torch.Tensor) -> torch.Tensor:
    """(N, 3, 2) F_goal, F_coh, F_sep stored in observations (N, 53) (DESIGN §3)."""
    return obs[..., _FORCES].reshape(*obs.shape[:-1], 3, 2)


class MultiHeadActor(nn.Module):
    """μ(O; θ_μ) of Multi-Head DDPG (paper §4.2.4, §4.3) over any subset of ``HEADS``.

    ``layout`` names the observation's slices (``observe.observation_layout``); every head
    but ``hold`` reads its force ``f_<head>`` there, ``hold`` mixes the zero vector. Those
    slices lie in the current observation, which leads the row: with a history the backbone
    (the weights, Eq. 15-17) reads the past observations too, the forces never do.

    ``logit_bound`` ``b > 0`` maps the logits ``z`` to ``b tanh(z / b)`` before the softmax, so
    no head's weight exceeds ``e^b / (e^b + (K - 1) e^-b)``; 0 leaves them as they are. It is
    a constant of the network, not a parameter: acting, evaluation and export all see it.
    """

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128),
                 heads: Sequence[str] = PAPER_HEADS, layout: dict[str, slice] | None = None,
                 logit_bound: float = 0.0):
        super().__init__()
        self.head_names = tuple(heads)
        self.logit_bound = float(logit_bound)
        layout = observation_layout(False, head_forces(self.head_names)) if layout is None \
            else layout
        self.backbone = nn.Sequential(*hidden_layers(obs_dim, hidden))
        # The behavioural heads, one scalar each, stacked as the rows of one linear layer.
        self.heads = nn.Linear(hidden[-1], len(self.head_names))
        self._paper = self.head_names == PAPER_HEADS
        columns, mask = [], []
        for name in self.head_names:
            if name == "hold":
                columns += [0, 0]
                mask.append(0.0)
            else:
                start = layout[f"f_{name}"].start
                columns += [start, start + 1]
                mask.append(1.0)
        self.register_buffer("_columns", torch.tensor(columns, dtype=torch.long),
                             persistent=False)
        self.register_buffer("_mask", torch.tensor(mask).unsqueeze(-1), persistent=False)
        self._has_hold = "hold" in self.head_names

    def head_forces(self, obs: torch.Tensor) -> torch.Tensor:
        """(N, K, 2): the force of each head, read from the observation (F_hold = 0)."""
        if self._paper:  # the 6 contiguous floats of OBS_LAYOUT, as the paper's actor reads
            return observed_forces(obs)
        forces = obs[..., self._columns].reshape(*obs.shape[:-1], len(self.head_names), 2)
        return forces * self._mask if self._has_hold else forces

    def role_logits(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 15-16: (α̃, β̃, γ̃, ...) = heads(backbone(O)), as ``b tanh(· / b)`` under a
        logit bound ``b``."""
        return self.bounded(self.heads(self.backbone(obs)))[0]

    def bounded(self, logits: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(b tanh(z / b), tanh(z / b))`` under a logit bound ``b``, else ``(z, None)``."""
        if self.logit_bound <= 0:
            return logits, None
        squashed = torch.tanh(logits / self.logit_bound)
        return self.logit_bound * squashed, squashed

    def role_weights(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 17: weights = softmax of the role logits."""
        return torch.softmax(self.role_logits(obs), dim=-1)

    def clip_to_range(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``action`` clipped per component to what ``Σ_k w_k F_k`` can take at ``obs``: a
        convex mix lies in the box between the least and the greatest of the head forces."""
        forces = self.head_forces(obs)
        return torch.minimum(torch.maximum(action, forces.amin(dim=-2)), forces.amax(dim=-2))

    def output(self, logits: torch.Tensor, obs: torch.Tensor
               ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor, torch.Tensor | None,
                                              torch.Tensor]]:
        """Eq. 17-20 from the heads' logits: ``a = Σ_k softmax(logits)_k F_k`` (as ``forward``,
        one batched product, the logit bound first); with ``(weights, forces, tanh(z / b),
        bounded logits)`` (the tanh None without a bound) for ``output_grad`` and a loss
        term on the logits."""
        logits, squashed = self.bounded(logits)
        weights, forces = torch.softmax(logits, dim=-1), self.head_forces(obs)
        return torch.bmm(weights.unsqueeze(-2), forces).squeeze(-2), (weights, forces,
                                                                        squashed, logits)

    @staticmethod
    def output_grad(saved: tuple[torch.Tensor, ...], grad_a: torch.Tensor,
                    extra: torch.Tensor | None = None) -> torch.Tensor:
        """∂L/∂logits from ∂L/∂a: ``g_w = F g_a``, then the softmax Jacobian
        ``w ⊙ (g_w - Σ_k w_k g_w,k)``, plus ``extra`` (a loss term's gradient with respect
        to the bounded logits, e.g. the head entropy's); under a logit bound times
        ``1 - tanh²(z / b)``."""
        weights, forces, squashed, _ = saved
        grad_w = torch.bmm(forces, grad_a.unsqueeze(-1)).squeeze(-1)
        grad = torch._softmax_backward_data(grad_w, weights, -1, weights.dtype)
        if extra is not None:
            grad = grad + extra
        if squashed is not None:
            grad = grad * (1.0 - squashed * squashed)
        return grad

    def explained(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(a, weights (N, K), forces (N, K, 2))`` with ``a`` of Eq. 18/20."""
        weights = self.role_weights(obs)
        forces = self.head_forces(obs)
        action = torch.einsum("nk,nkd->nd", weights, forces)
        return action, weights, forces

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Eq. 20: ``a_cont = Σ_k w_k F_k`` (α F_goal + β F_coh + γ F_sep by default) (N, 2)."""
        weights = self.role_weights(obs)
        return (weights.unsqueeze(-1) * self.head_forces(obs)).sum(dim=-2)


class PlainActor(nn.Module):
    """Standard DDPG actor: 2x128 ReLU MLP -> tanh 2-D control vector (DESIGN §6)."""

    def __init__(self, obs_dim: int, hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.body = nn.Sequential(nn.Sequential(*hidden_layers(obs_dim, hidden)),
                                  nn.Linear(hidden[-1], 2), nn.Tanh())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(obs)

    def clip_to_range(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """``action`` clipped to the tanh output's range [-1, 1]."""
        return action.clamp(-1.0, 1.0)

    @staticmethod
    def output(pre: torch.Tensor, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``a = tanh(pre)``, with ``a`` for ``output_grad``."""
        action = torch.tanh(pre)
        return action, action

    @staticmethod
    def output_grad(action: torch.Tensor, grad_a: torch.Tensor) -> torch.Tensor:
        """∂L/∂pre = ∂L/∂a ⊙ (1 - a²)."""
        return grad_a * (1.0 - action * action)


class CentralCritic(nn.Module):
    """``Q(s, o_i, a_i)``: 2x128 ReLU MLP over [state, observation, action] -> scalar."""

    def __init__(self, state_dim: int, obs_dim: int, action_dim: int = 2,
                 hidden: Sequence[int] = (128, 128)):
        super().__init__()
        self.body = nn.Sequential(nn.Sequential(*hidden_layers(state_dim + obs_dim + action_dim,
                                                               hidden)),
                                  nn.Linear(hidden[-1], 1))

    def forward(self, state: torch.Tensor, obs: torch.Tensor, action: torch.Tensor
                ) -> torch.Tensor:
        return self.body(torch.cat([state, obs, action], dim=-1)).squeeze(-1)


# The in-place ReLU backward, looked up once: ``torch.ops`` resolves the name on every access.
_RELU_BACKWARD = torch.ops.aten.threshold_backward.grad_input


def _check_no_grad() -> None:
    if torch.is_grad_enabled():
        raise RuntimeError("MLPPass runs under torch.no_grad(): its out= products of "
                           "parameters have no autograd")


class MLPPass:
    """Hand-written forward and backward of ``module``'s ``Linear -> ReLU -> ... -> Linear``
    stack (every ``nn.Linear`` in registration order, ReLU between them), without autograd.

    With ``h_0 = x``, ``h_l = relu(h_{l-1} W_lᵀ + b_l)`` and the last layer left linear, the
    backward of ``g = ∂L/∂out`` runs from the last layer down:
    ``∂L/∂W_l = gᵀ h_{l-1}``, ``∂L/∂b_l = Σ_n g``, ``g <- (g W_l) ⊙ [h_{l-1} > 0]``; the weight
    gradients are written into each parameter's ``.grad``. The activations of the last
    ``forward`` are kept in buffers reused from call to call, so a ``backward`` belongs to the
    ``forward`` just before it. The results equal autograd's to rounding. Both passes run
    under ``torch.no_grad()`` (the caller's: a context entered per call costs more than the
    small layers' arithmetic).
    """

    def __init__(self, module: nn.Module, grads: torch.Tensor | None = None):
        """``grads``: a flat tensor laid out as ``flatten_parameters(module)``, whose views
        become the parameters' ``.grad`` and take every weight gradient ``backward`` writes
        (None: each ``.grad`` is made on the first ``backward``)."""
        linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
        if not linears or any(m.bias is None for m in linears):
            raise ValueError(f"MLPPass: {type(module).__name__} needs Linear layers with bias")
        # Views of the parameters, made once: in-place updates (Adam, Polyak, loading) keep them
        # current.
        self.weights = [m.weight for m in linears]
        self.biases = [m.bias for m in linears]
        self.weights_t = [w.t() for w in self.weights]
        self._weight_grads: list[torch.Tensor] | None = None
        if grads is not None:
            params = list(module.parameters())
            views = dict(zip(params, flat_views(params, grads), strict=True))
            for p, view in views.items():
                p.grad = view
            self._weight_grads = [views[w] for w in self.weights]
            self._bias_grads = [views[b] for b in self.biases]
        self._first_columns: dict[tuple[int, int | None], torch.Tensor] = {}
        self._batch = -1
        self._input: torch.Tensor | None = None

    def _allocate(self, x: torch.Tensor) -> None:
        n = self._batch = x.shape[0]
        self._outs = [x.new_empty((n, w.shape[0])) for w in self.weights]
        self._grads = [x.new_empty((n, w.shape[0])) for w in self.weights[:-1]]
        self._hidden = list(zip(self.biases[:-1], self.weights_t[:-1], self._outs[:-1],
                                strict=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The last layer's output (before any output activation), (N, out)."""
        _check_no_grad()
        if x.shape[0] != self._batch:
            self._allocate(x)
        self._input = h = x
        for b, w_t, out in self._hidden:
            # ReLU in place: the kept h_l is also its backward mask
            h = torch.addmm(b, h, w_t, out=out).clamp_min_(0.0)
        return torch.addmm(self.biases[-1], h, self.weights_t[-1], out=self._outs[-1])

    def backward(self, grad: torch.Tensor, weight_grads: bool = True,
                 input_columns: slice | None = None) -> torch.Tensor | None:
        """Back-propagate ``grad`` (∂L/∂out); with ``weight_grads`` set each parameter's
        ``.grad``, and return ∂L/∂x of ``input_columns`` (None: no input gradient)."""
        _check_no_grad()
        if self._input is None:
            raise RuntimeError("MLPPass.backward needs a forward first")
        if weight_grads and self._weight_grads is None:
            for p in (*self.weights, *self.biases):
                p.grad = torch.empty_like(p)
            self._weight_grads = [w.grad for w in self.weights]
            self._bias_grads = [b.grad for b in self.biases]
        inputs = [self._input, *self._outs[:-1]]
        for i in range(len(self.weights) - 1, -1, -1):
            if weight_grads:
                torch.mm(grad.t(), inputs[i], out=self._weight_grads[i])
                torch.sum(grad, dim=0, out=self._bias_grads[i])
            if i > 0:
                grad = torch.mm(grad, self.weights[i], out=self._grads[i - 1])
                # ReLU backward: zero where h_{l-1} = relu(pre) is 0, i.e. where pre <= 0
                _RELU_BACKWARD(grad, self._outs[i - 1], 0.0, grad_input=grad)
            elif input_columns is not None:
                return torch.mm(grad, self._columns(input_columns))
        return None

    def _columns(self, columns: slice) -> torch.Tensor:
        """The first layer's ``columns`` (out, c), copied into a reused row-major (c, out)
        buffer and returned as its transpose: a product with the strided slice itself costs
        several times more."""
        key = (columns.start, columns.stop)
        view = self.weights[0][:, columns]
        if key not in self._first_columns:
            self._first_columns[key] = view.new_empty((view.shape[1], view.shape[0]))
        return self._first_columns[key].copy_(view.t()).t()
