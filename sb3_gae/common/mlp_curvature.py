"""
Curvature products of an MLP by hand: the policy's Fisher matrix and the critic's Gauss–Newton matrix.

Both trust-region steps need products ``H v`` with ``H = Jᵀ D J / N``, where ``J`` is the Jacobian of the
network's output over the batch with respect to its parameters and ``D`` is diagonal: ``1/σ²`` per action
dimension for a diagonal Gaussian policy (its Fisher matrix is exactly the Hessian of the mean KL at
θ_old, paper §6.1; ``log_std`` adds ``2 I``), ``1`` for the critic (Eq. 26's Gauss–Newton matrix). The
generic routines of :mod:`sb3_gae.common.trust_region` get these products from autograd by differentiating a
gradient (double backward), which costs several backward passes through a graph of the graph.

For a plain chain of ``Linear`` / ``ReLU`` / ``Tanh`` layers (SB3's ``MlpExtractor`` and its heads) the same
products take a handful of matrix products: one forward pass stores each layer's input and each
activation's derivative, then ``J v`` is the forward-mode tangent (``dz = a dWᵀ + db + da Wᵀ``) and
``Jᵀ u`` the reverse-mode cotangent (``dW = uᵀ a``, ``db = Σ u``, ``da = u W``). No graph is built.
``GAETRPO`` uses them where the policy has that shape and falls back to autograd otherwise; tests check
both against each other and against explicit Jacobians.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch as th
from torch import nn

from sb3_gae.common.policy_shapes import mlp_layers

__all__ = ["MLPCurvature", "gaussian_fisher_product_fn", "mlp_gauss_newton_product_fn"]


class MLPCurvature:
    """
    ``J v`` and ``Jᵀ u`` of a chain of ``nn.Linear`` / ``nn.ReLU`` / ``nn.Tanh`` layers, linearised at a batch.

    :param layers: the chain, in order (``nn.Sequential`` members flattened; ``nn.Identity`` skipped)
    """

    def __init__(self, layers: Sequence[nn.Module]):
        self.layers = list(layers)
        self.linears = [layer for layer in self.layers if isinstance(layer, nn.Linear)]
        self.parameters = [p for layer in self.linears for p in (layer.weight, layer.bias) if p is not None]
        self._inputs: list[th.Tensor] = []
        # _between[i]: product of the activation derivatives applied to linear i's output before it reaches
        # linear i + 1 (the last entry: after the last linear), or None when no activation sits there
        self._between: list[th.Tensor | None] = []

    @classmethod
    def of(cls, *modules: nn.Module) -> MLPCurvature | None:
        """The chain made of ``modules`` (:func:`~sb3_gae.common.policy_shapes.mlp_layers`), or None if unsupported."""
        layers = mlp_layers(*modules)
        if not layers or not isinstance(layers[0], nn.Linear):
            return None
        return cls(layers)

    def linearize(self, x: th.Tensor) -> th.Tensor:
        """Forward pass at the batch ``x`` (no graph), storing what the products need; returns the output."""
        self._inputs, self._between = [], []
        with th.no_grad():
            h = x
            for layer in self.layers:
                if isinstance(layer, nn.Linear):
                    self._inputs.append(h)
                    self._between.append(None)
                    h = layer(h)
                    continue
                h = layer(h)
                derivative = (h > 0).to(h.dtype) if isinstance(layer, nn.ReLU) else 1.0 - h * h
                previous = self._between[-1]
                self._between[-1] = derivative if previous is None else previous * derivative
        return h

    def jvp(self, tangents: Sequence[th.Tensor]) -> th.Tensor:
        """``J v`` for the parameter tangents ``tangents`` (in the order of ``self.parameters``): shape of the output."""
        dz: th.Tensor | None = None
        k = 0
        for i, layer in enumerate(self.linears):
            tangent_w = tangents[k]
            tangent_b = tangents[k + 1] if layer.bias is not None else None
            k += 1 if layer.bias is None else 2
            x = self._inputs[i]
            z = th.mm(x, tangent_w.t()) if tangent_b is None else th.addmm(tangent_b, x, tangent_w.t())
            if dz is not None:
                z = th.addmm(z, dz, layer.weight.detach().t())
            between = self._between[i]
            dz = z if between is None else z * between
        assert dz is not None
        return dz

    def vjp(self, u: th.Tensor) -> list[th.Tensor]:
        """``Jᵀ u`` for a cotangent ``u`` of the output's shape, one tensor per parameter (order of ``self.parameters``)."""
        grads: list[th.Tensor] = []
        for i in range(len(self.linears) - 1, -1, -1):
            layer = self.linears[i]
            between = self._between[i]
            if between is not None:
                u = u * between
            layer_grads = [th.mm(u.t(), self._inputs[i])]
            if layer.bias is not None:
                layer_grads.append(u.sum(0))
            grads[:0] = layer_grads
            if i > 0:
                u = th.mm(u, layer.weight.detach())
        return grads


def _flat_tangents(vector: th.Tensor, parameters: Sequence[nn.Parameter]) -> list[th.Tensor]:
    out, start = [], 0
    for param in parameters:
        out.append(vector[start : start + param.numel()].view_as(param))
        start += param.numel()
    return out


def _scatter(grads: Sequence[th.Tensor], chain: Sequence[int], n_parameters: int) -> list[th.Tensor]:
    """The MLP's flattened gradients at their positions in the parameter list (others left empty)."""
    out: list[th.Tensor] = [th.empty(0)] * n_parameters
    for i, grad in zip(chain, grads, strict=True):
        out[i] = grad.reshape(-1)
    return out


def _positions(parameters: Sequence[th.Tensor], subset: Sequence[th.Tensor]) -> list[int] | None:
    index = {id(p): i for i, p in enumerate(parameters)}
    if any(id(p) not in index for p in subset):
        return None
    return [index[id(p)] for p in subset]


def gaussian_fisher_product_fn(
    curvature: MLPCurvature,
    features: th.Tensor,
    parameters: Sequence[nn.Parameter],
    log_std: nn.Parameter,
    damping: float,
) -> Callable[[th.Tensor], th.Tensor] | None:
    """
    ``v -> (F + damping I) v`` for a diagonal Gaussian policy whose mean is ``curvature``'s MLP of ``features``
    and whose ``log_std`` is state-independent: F is the Hessian at θ_old of the mean over states of
    KL(π_old ‖ π) summed over action dimensions, i.e. ``Jᵀ diag(1/σ²) J / N`` for the mean's parameters,
    ``2 I`` for ``log_std``, no cross terms.

    :param curvature: the mean's MLP (``policy_net`` then ``action_net``)
    :param features: the policy's features for the batch (no parameters of their own)
    :param parameters: the policy parameters, in the order of the flat vectors (the MLP's and ``log_std``)
    :param log_std: the state-independent log standard deviation
    :param damping: added multiple of the identity
    :return: the product function, or None if ``parameters`` are not exactly the MLP's and ``log_std``
    """
    chain = _positions(parameters, curvature.parameters)
    std_position = _positions(parameters, [log_std])
    if chain is None or std_position is None or len(parameters) != len(chain) + 1:
        return None
    curvature.linearize(features)
    scale = th.exp(-2.0 * log_std.detach()) / features.shape[0]  # diag(1/σ²) / N

    def product(vector: th.Tensor) -> th.Tensor:
        tangents = _flat_tangents(vector, parameters)
        grads = curvature.vjp(curvature.jvp([tangents[i] for i in chain]) * scale)
        out = _scatter(grads, chain, len(parameters))
        out[std_position[0]] = 2.0 * tangents[std_position[0]].reshape(-1)
        return th.cat(out) + damping * vector

    return product


def mlp_gauss_newton_product_fn(
    curvature: MLPCurvature,
    features: th.Tensor,
    parameters: Sequence[nn.Parameter],
    sigma2: float,
    damping: float,
) -> Callable[[th.Tensor], th.Tensor] | None:
    """
    ``v -> (JᵀJ / N + damping I) v / σ²`` with ``J = ∂V_φ(s_n)/∂φ``: the critic's constraint curvature of
    Eq. 26, as :func:`sb3_gae.common.trust_region.gauss_newton_product_fn` computes it, by hand.

    :param curvature: the value function's MLP (``value_net`` of the extractor, then the value head)
    :param features: the critic's features for the batch (no parameters of their own)
    :param parameters: the critic parameters, in the order of the flat vectors (exactly the MLP's)
    :param sigma2: σ² of Eq. 26
    :param damping: added multiple of the identity (inside the 1/σ² scaling)
    :return: the product function, or None if ``parameters`` are not exactly the MLP's
    """
    chain = _positions(parameters, curvature.parameters)
    if chain is None or len(parameters) != len(chain):
        return None
    curvature.linearize(features)
    n = features.shape[0]

    def product(vector: th.Tensor) -> th.Tensor:
        tangents = _flat_tangents(vector, parameters)
        grads = curvature.vjp(curvature.jvp([tangents[i] for i in chain]) / n)
        return (th.cat(_scatter(grads, chain, len(parameters))) + damping * vector) / sigma2

    return product
