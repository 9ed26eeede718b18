"""TD3's networks: a deterministic actor (the policy's ``mode``, flat or composite, from
``composer.policies``) and twin critics."""

from __future__ import annotations

from typing import NamedTuple

import jax

from composer.networks import Critic
from composer.policies import Policy


class TD3Networks(NamedTuple):
    policy: Policy
    critic: Critic


def make_networks(policy: Policy, hidden=(300, 300)) -> TD3Networks:
    return TD3Networks(policy=policy, critic=Critic(hidden=tuple(hidden), n=2))


def deterministic_action(policy: Policy, params, obs: jax.Array, features=(), context=None) -> jax.Array:
    """The actor μ(s): the policy's deterministic action (a flat policy's tanh of its mean; the
    composite's tanh of the softmax(q/T)-weighted skill means), differentiable in ``params``.
    ``features``: the policy's features of ``obs`` where the replay kept them, else ``()``.
    ``context``: ``policy.context`` of ``obs`` (its goal part may differ), else ``None``."""
    cached = features if jax.tree.leaves(features) else None
    return policy.mode(params, obs, cached, context)[0]
