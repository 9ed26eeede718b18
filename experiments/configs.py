"""One config per paper experiment, with the paper's defaults except where a line says why.

``EXPERIMENTS[env]`` is what ``make train ENV=env`` runs; ``SKILLS[env]`` what
``make skills ENV=env`` runs. Both are overridable from the command line.
"""

from __future__ import annotations

from composer.config import CompositeConfig, Config, SACConfig, TrainConfig

# Multi-goal point mass (paper section 5.3). Composite SAC over the four shipped skills.
# The paper's SAC values (lr 3e-4, gamma 0.99, tau 0.005, batch 256, T = 0.5), with a
# shorter run and smaller replay than its 1e6: the whole job fits a 2-core CPU.
POINTMASS = Config(
    env="pointmass",
    policy="composite",
    sac=SACConfig(batch_size=256, init_alpha=0.1),
    composite=CompositeConfig(),
    train=TrainConfig(num_envs=16, epochs=20, steps_per_epoch=1600, updates_per_step=2,
                      buffer_size=100_000, warmup_steps=1000, eval_episodes=100, seeds=3),
)

POINTMASS_SKILLS = Config(
    env="pointmass",
    policy="flat",
    sac=SACConfig(batch_size=256, init_alpha=0.1),
    train=TrainConfig(num_envs=16, epochs=5, steps_per_epoch=1600, updates_per_step=4,
                      buffer_size=100_000, warmup_steps=1000, eval_episodes=32, seeds=1),
)

# The pusher's two skills (push down, push left): the released 128x128 networks; the paper's
# budget is 0.1M steps per skill, this is a third of it, enough to check the scene on a CPU.
PUSHER_SKILLS = Config(
    env="pusher",
    policy="flat",
    sac=SACConfig(batch_size=256, hidden=(128, 128), init_alpha=0.1),
    train=TrainConfig(num_envs=16, epochs=10, steps_per_epoch=3200, updates_per_step=2,
                      buffer_size=100_000, warmup_steps=2000, eval_episodes=32, seeds=1),
)

EXPERIMENTS = {"pointmass": POINTMASS}
SKILLS = {"pointmass": POINTMASS_SKILLS, "pusher": PUSHER_SKILLS}
