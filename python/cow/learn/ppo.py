"""PPO's arithmetic: generalized advantage estimation over a rollout and the clipped surrogate
loss, on [T, N] tensors (T steps of N envs) with masks for the steps that are not transitions.

A rollout step is ``valid`` unless it is the vector env's autoreset step (the step after an
episode ended: its action is ignored and its reward is 0), which takes no part in the loss.
An episode that ends ``terminated`` (STOP) bootstraps from 0; one ``truncated`` at the step
limit bootstraps from the value of its final observation, which is the next step's value
(the autoreset step still sees the ended episode's last frame and GRU state).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def gae(rewards, values, next_value, terminated, truncated, valid, gamma: float, lam: float):
    """Advantages and returns [T, N]: rewards, values, terminated, truncated, valid [T, N];
    next_value [N] is the value after the last step. Invalid steps get 0 advantage."""
    steps = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(next_value)
    for t in reversed(range(steps)):
        following = next_value if t + 1 == steps else values[t + 1]
        alive = (~terminated[t]).to(rewards.dtype)
        delta = rewards[t] + gamma * following * alive - values[t]
        ended = (terminated[t] | truncated[t]).to(rewards.dtype)
        running = delta + gamma * lam * (1.0 - ended) * running
        running = running * valid[t].to(rewards.dtype)
        advantages[t] = running
    return advantages, advantages + values


@dataclass
class LossTerms:
    total: torch.Tensor
    policy: torch.Tensor
    value: torch.Tensor
    entropy: torch.Tensor
    approx_kl: torch.Tensor
    clip_fraction: torch.Tensor


def ppo_loss(logits, actions, old_log_probs, advantages, returns, values, valid, clip: float,
             value_coef: float, entropy_coef: float) -> LossTerms:
    """The clipped surrogate, 0.5 (V - R)^2 and the entropy bonus, each a mean over the valid
    steps: total = policy + value_coef * value - entropy_coef * entropy. `advantages` are used
    as given (normalize them first)."""
    mask = valid.to(logits.dtype)
    count = mask.sum().clamp(min=1.0)

    def mean(x):
        return (x * mask).sum() / count

    distribution = torch.distributions.Categorical(logits=logits)
    log_probs = distribution.log_prob(actions)
    ratio = torch.exp(log_probs - old_log_probs)
    surrogate = torch.min(ratio * advantages, ratio.clamp(1.0 - clip, 1.0 + clip) * advantages)
    policy = -mean(surrogate)
    value = 0.5 * mean((values - returns) ** 2)
    entropy = mean(distribution.entropy())
    with torch.no_grad():
        approx_kl = mean((ratio - 1.0) - (log_probs - old_log_probs))
        clip_fraction = mean(((ratio - 1.0).abs() > clip).to(logits.dtype))
    total = policy + value_coef * value - entropy_coef * entropy
    return LossTerms(total, policy, value, entropy, approx_kl, clip_fraction)


def normalize_advantages(advantages, valid):
    """(A - mean) / (std + 1e-8) over the valid steps; invalid steps stay 0."""
    mask = valid.to(advantages.dtype)
    count = mask.sum().clamp(min=1.0)
    mean = (advantages * mask).sum() / count
    variance = (((advantages - mean) * mask) ** 2).sum() / count
    return (advantages - mean) / (variance.sqrt() + 1e-8) * mask
