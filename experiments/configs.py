"""One config per paper experiment, with the paper's defaults except where a line says why.

``EXPERIMENTS[env]`` is what ``make train ENV=env`` runs; ``SKILLS[env]`` what
``make skills ENV=env`` runs. Both are overridable from the command line.
"""

from __future__ import annotations

import dataclasses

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

# Two seeds of each of the four skills in one program; the better one by its checks is kept.
POINTMASS_SKILLS = Config(
    env="pointmass",
    policy="flat",
    sac=SACConfig(batch_size=256, init_alpha=0.1),
    train=TrainConfig(num_envs=16, epochs=5, steps_per_epoch=1600, updates_per_step=4,
                      buffer_size=100_000, warmup_steps=1000, eval_episodes=32, seeds=2),
)

# The skills below are sized for one GPU: each family's skills train together, 2 seeds
# each, in one vmapped program, within the paper's budgets (ant and cheetah 0.25M env
# steps per skill, pusher 0.1M) and with many gradient updates per env step instead of
# more env steps (SAC's sample efficiency is what the budget buys). On a CPU pass smaller
# values, e.g. train.epochs=2.
# The ant's four skills (up, down, left, right): 64 envs per trial, 2 trials per skill.
ANT_SKILLS = Config(
    env="ant",
    policy="flat",
    sac=SACConfig(batch_size=256, hidden=(256, 256), init_alpha=0.1),
    train=TrainConfig(num_envs=64, epochs=20, steps_per_epoch=12160, updates_per_step=64,
                      buffer_size=250_000, warmup_steps=5120, eval_episodes=64, seeds=2,
                      checkpoint_every=5),
)

# The pusher's two skills (push down, push left): the released 128x128 networks, 0.1M steps.
PUSHER_SKILLS = dataclasses.replace(
    ANT_SKILLS, env="pusher", sac=dataclasses.replace(ANT_SKILLS.sac, hidden=(128, 128)),
    # One update per env step: at one per two, push left ended 0.25 from its line after 0.1M
    # steps (CPU, 16 envs); at one per step, 0.09.
    train=dataclasses.replace(ANT_SKILLS.train, epochs=10, steps_per_epoch=9472, updates_per_step=64,
                              buffer_size=100_000),
)

# The half-cheetah's two skills (run, jump): the ant's sizes.
CHEETAH_SKILLS = dataclasses.replace(ANT_SKILLS, env="halfcheetah")

EXPERIMENTS = {"pointmass": POINTMASS}
# HIRO's low-torque ant (gear 30): the ant's settings.
ANT_LOW_TORQUE_SKILLS = dataclasses.replace(ANT_SKILLS, env="ant_low_torque")

SKILLS = {"pointmass": POINTMASS_SKILLS, "pusher": PUSHER_SKILLS, "ant": ANT_SKILLS,
          "ant_low_torque": ANT_LOW_TORQUE_SKILLS, "halfcheetah": CHEETAH_SKILLS}
