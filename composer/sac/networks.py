"""SAC's networks: a policy (flat or composite, from ``composer.policies``), twin critics,
and for the paper's Appendix A.1 variant a state-value network."""

from __future__ import annotations

from typing import NamedTuple, Optional

from composer.networks import Critic, ValueNetwork
from composer.policies import Policy


class SACNetworks(NamedTuple):
    policy: Policy
    critic: Critic
    value: Optional[ValueNetwork]


def make_networks(policy: Policy, hidden=(256, 256), value_network: bool = False) -> SACNetworks:
    return SACNetworks(
        policy=policy,
        critic=Critic(hidden=tuple(hidden), n=2),
        value=ValueNetwork(hidden=tuple(hidden)) if value_network else None,
    )
