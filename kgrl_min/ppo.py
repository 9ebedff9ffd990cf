"""PPO for discrete actions, written out in one file in the manner of CleanRL.

Settings (:class:`kgrl_min.configs.PPOConfig`; defaults) are those of rl-starter-files,
the code base the paper's MiniGrid results come from (App. B.4): 16 envs x 128 frames per update, 4 epochs of minibatches of 256,
Adam(lr 1e-3, eps 1e-8), gamma 0.99, GAE lambda 0.95, clip 0.2 on the ratio and on the value,
entropy 0.01, value 0.5, gradient norm 0.5, no advantage normalisation, no recurrence.
An episode's end (terminated or truncated) cuts the bootstrap, as there.

The loss is computed on the actor's *fused* distribution pi(.|s) (eq. 5 for KIAN), so the
entropy bonus is that of the fused policy, and log-probabilities are log pi(a|s).
With ``bc_coef > 0`` (method ``ppo_bc``) the loss adds ``bc_coef * KL(pi_G || pi)``, where pi_G
is the uniform mixture of the knowledge set (RL+BC; the reference uses 0.001).

The knowledge set's numpy output becomes the actors' tensor in one place,
:func:`kgrl_min.actors.knowledge_tensor` (through the per-view memo of
:class:`kgrl_min.knowledge.minigrid.KnowledgeMemo`), once per rollout step; the rollout
buffer keeps those tensors for the update.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from tqdm import tqdm

from .actors import ActorCritic, change_knowledge, knowledge_tensor, make_actor
from .checkpoint import (
    CheckpointError,
    load_optimizer_state,
    load_state,
    optimizer_state,
    restore_rng,
)
from .configs import PPOConfig
from .envs import agent_actions, n_actions_of
from .knowledge import KnowledgeSet, knowledge_for
from .knowledge.minigrid import KnowledgeMemo
from .knowledge.schedule import change_seed, change_text, subset
from .metrics import MetricsCSV
from .nets import Diverged, adam, adam_again, divergence
from .vec import GroupedVectorEnv

LOG_EPS = 1e-12


def gae(rewards, values, dones, last_value, gamma: float, lam: float):
    """Generalised advantage estimation over a (T, N) rollout.

    ``dones[t]`` marks that the episode ended *at* step t (the obs after it is a new episode's
    first), so the bootstrap from t + 1 is cut there. Returns (advantages, returns), (T, N).
    """
    T = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(last_value)
    for t in reversed(range(T)):
        next_value = last_value if t == T - 1 else values[t + 1]
        mask = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_value * mask - values[t]
        last = delta + gamma * lam * mask * last
        adv[t] = last
    return adv, adv + values


def sample(probs: torch.Tensor) -> torch.Tensor:
    """One action per row of ``probs`` by inverting the CDF (torch's global RNG, so seeded)."""
    # u in (0, 1]: a zero-probability first action is never drawn
    u = 1.0 - torch.rand(probs.shape[0], 1)
    below = probs.cumsum(-1) < u * probs.sum(-1, keepdim=True)
    return below.sum(-1).clamp_max(probs.shape[-1] - 1)


def log_prob_entropy(probs: torch.Tensor, actions: torch.Tensor):
    """log pi(a|s) and H(pi(.|s)) of a batch of distributions (B, A)."""
    logp = probs.clamp_min(LOG_EPS).log()
    return logp.gather(1, actions[:, None]).squeeze(1), -(probs * logp).sum(-1)


@dataclass
class Rollout:
    """Preallocated (T, N, ...) buffers of one PPO update."""

    obs: torch.Tensor
    knowledge: torch.Tensor | None
    actions: torch.Tensor
    logprobs: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor

    @classmethod
    def empty(cls, T, N, obs_shape, n_knowledge, n_actions, with_knowledge):
        z = lambda *s, dtype=torch.float32: torch.zeros(*s, dtype=dtype)  # noqa: E731
        return cls(
            obs=z(T, N, *obs_shape, dtype=torch.uint8),
            knowledge=z(T, N, n_knowledge, n_actions) if with_knowledge else None,
            actions=z(T, N, dtype=torch.long),
            logprobs=z(T, N),
            values=z(T, N),
            rewards=z(T, N),
            dones=z(T, N),
        )


@dataclass
class EpisodeLog:
    """Returns of finished episodes; ``return_mean`` is rl-starter-files' running mean: the
    episodes that ended in this update, or the last ``window`` ones if fewer ended. It stays
    NaN until ``window`` episodes have ended: early on only the short (successful) episodes
    have finished, and a mean over one or two of them says nothing."""

    window: int
    returns: list = field(default_factory=list)
    lengths: list = field(default_factory=list)
    since_update: int = 0

    def add(self, ret, length):
        self.returns.append(float(ret))
        self.lengths.append(int(length))
        self.since_update += 1

    def summary(self):
        n = max(self.since_update, self.window)
        r, l = self.returns[-n:], self.lengths[-n:]
        self.since_update = 0
        if len(self.returns) < self.window:
            return {
                "return_mean": float("nan"),
                "return_std": float("nan"),
                "episode_len": float("nan"),
            }
        return {
            "return_mean": float(np.mean(r)),
            "return_std": float(np.std(r)),
            "episode_len": float(np.mean(l)),
        }


class PPO:
    """Owns the vector env, the actor, its optimiser and the rollout buffers."""

    def __init__(
        self,
        env_id: str,
        actor: ActorCritic,
        kset: KnowledgeSet,
        cfg: PPOConfig,
        seed: int = 0,
    ):
        self.cfg, self.actor, self.kset, self.seed = cfg, actor, kset, seed
        self.envs = GroupedVectorEnv(
            env_id, cfg.n_envs, seed, cfg.env_groups, cfg.pipeline, cfg.view_size
        )
        # the agent's outputs: the env's actions, or its first six (App. B.2.1): indices
        # 0-5 are MiniGrid's own, so a sampled action goes to the env as it is
        env_actions = int(self.envs.single_action_space.n)
        self.n_actions = agent_actions(env_actions, cfg.actions)
        if actor.n_actions != self.n_actions:
            self.envs.close()
            raise ValueError(
                f"actor has {actor.n_actions} actions, {env_id} has {self.n_actions}"
            )
        try:
            actor.check_knowledge_set(kset.names)
        except ValueError:
            self.envs.close()
            raise
        self.with_knowledge = actor.uses_knowledge or cfg.bc_coef > 0
        if self.with_knowledge and len(kset) == 0:
            self.envs.close()
            raise ValueError("this method needs a non-empty knowledge set")
        self.knowledge_memo = KnowledgeMemo(kset, self.n_actions)
        params = [p for p in actor.parameters() if p.requires_grad]
        self.optimizer = (
            # fused: one kernel per step over all tensors, exact square roots (nets.adam)
            adam(params, lr=cfg.lr, eps=cfg.adam_eps)
            if actor.learns
            else None
        )
        self.obs = self.envs.reset().copy()
        self.buf = Rollout.empty(
            cfg.n_steps,
            cfg.n_envs,
            self.obs.shape[1:],
            len(kset),
            self.n_actions,
            self.with_knowledge,
        )
        self.ep_return = np.zeros(cfg.n_envs)
        self.ep_len = np.zeros(cfg.n_envs, dtype=np.int64)
        self.episodes = EpisodeLog(window=cfg.n_envs)
        self.frames = 0
        self.weights_sum = None

    def set_knowledge(self, kset: KnowledgeSet) -> None:
        """Use ``kset`` from the next rollout on (the actor has been changed to it, e.g.
        by :func:`kgrl_min.actors.change_knowledge`): every parameter the optimiser had
        keeps its Adam state, a new one starts fresh, a removed one is dropped."""
        self.actor.check_knowledge_set(kset.names)
        if self.with_knowledge and len(kset) == 0:
            raise ValueError("this method needs a non-empty knowledge set")
        self.kset = kset
        self.knowledge_memo = KnowledgeMemo(kset, self.n_actions)
        if self.optimizer is not None:
            self.optimizer = adam_again(
                self.optimizer, [p for p in self.actor.parameters() if p.requires_grad])
        self.buf = Rollout.empty(self.cfg.n_steps, self.cfg.n_envs, self.obs.shape[1:],
                                 len(kset), self.n_actions, self.with_knowledge)

    def knowledge(self, obs_np):
        if not self.with_knowledge:
            return None
        # the set's rows remembered per view; the rollout buffer keeps these tensors, so
        # an update reads the knowledge its rollout saw without converting again
        return knowledge_tensor(self.knowledge_memo, obs_np, self.n_actions)

    @torch.no_grad()
    def act(self, t: int, g: int, obs_np: np.ndarray):
        """Sample actions for env group ``g`` at step ``t`` and record them in the buffer."""
        b, sl = self.buf, self.envs.slices[g]
        obs_t = torch.from_numpy(obs_np)
        know = self.knowledge(obs_np)
        probs, value, extras = self.actor(obs_t, know)
        action = sample(probs)
        b.obs[t, sl], b.actions[t, sl], b.values[t, sl] = obs_t, action, value
        # pi(a|s) now, its log once per rollout in collect(): the same numbers, fewer calls
        b.logprobs[t, sl] = probs.gather(1, action[:, None]).squeeze(1)
        if know is not None:
            b.knowledge[t, sl] = know
        if "w_hat" in extras:
            self._w_sum += extras["w_hat"].sum(0)
        return action.numpy()

    def record(self, t: int, g: int, reward, term, trunc) -> None:
        """Store the outcome of step ``t`` for group ``g`` and book finished episodes."""
        sl = self.envs.slices[g]
        done = term | trunc
        self._rewards[t, sl] = reward
        self._dones[t, sl] = done
        ret, length = self.ep_return[sl], self.ep_len[sl]  # views: updated in place
        ret += reward
        length += 1
        for i in np.flatnonzero(done):
            self.episodes.add(ret[i], length[i])
        ret[done] = 0.0
        length[done] = 0

    @torch.no_grad()
    def collect(self):
        """One rollout of n_steps x n_envs frames with the current policy.

        Groups take turns: the actor works on one group while the worker steps the other.
        """
        T, groups = self.cfg.n_steps, range(len(self.envs.slices))
        self._w_sum = torch.zeros(1 + len(self.kset))
        self._rewards = np.zeros(
            (T, self.cfg.n_envs), np.float32
        )  # numpy while stepping: cheaper
        self._dones = np.zeros((T, self.cfg.n_envs), np.float32)
        obs = [self.obs[sl] for sl in self.envs.slices]
        for t in range(T):
            for g in groups:
                if t > 0:
                    o, r, te, tr = self.envs.step_wait(g)
                    self.record(t - 1, g, r, te, tr)
                    obs[g] = o
                self.envs.step_async(g, self.act(t, g, obs[g]))
        for g in groups:
            o, r, te, tr = self.envs.step_wait(g)
            self.record(T - 1, g, r, te, tr)
        self.obs = self.envs.obs.copy()
        self.buf.logprobs.clamp_min_(LOG_EPS).log_()  # act() stored pi(a|s)
        self.buf.rewards.copy_(torch.from_numpy(self._rewards))
        self.buf.dones.copy_(torch.from_numpy(self._dones))
        self.frames += T * self.cfg.n_envs
        self.weights_sum = (
            self._w_sum / (T * self.cfg.n_envs) if self._w_sum.abs().sum() > 0 else None
        )
        last_value = self.actor.value(torch.from_numpy(self.obs))
        b = self.buf
        return gae(
            b.rewards,
            b.values,
            b.dones,
            last_value,
            self.cfg.gamma,
            self.cfg.gae_lambda,
        )

    def update(self, advantages, returns):
        """cfg.epochs passes of clipped-PPO minibatch steps over the rollout."""
        cfg, b = self.cfg, self.buf
        if not self.actor.learns:
            return {}
        n = cfg.n_steps * cfg.n_envs
        flat = lambda x: x.reshape(n, *x.shape[2:])  # noqa: E731
        obs, acts, old_logp, old_v = (
            flat(b.obs),
            flat(b.actions),
            flat(b.logprobs),
            flat(b.values),
        )
        know = flat(b.knowledge) if b.knowledge is not None else None
        adv, ret = flat(advantages), flat(returns)
        if cfg.bc_coef > 0:
            target = know.mean(dim=1)  # pi_G: the uniform mixture of the knowledge set
        stats = []
        for _ in range(cfg.epochs):
            perm = torch.randperm(n)
            for start in range(0, n, cfg.batch_size):
                idx = perm[start : start + cfg.batch_size]
                k = know[idx] if know is not None else None
                probs, value, extras = self.actor(
                    obs[idx], k if self.actor.uses_knowledge else None
                )
                logp, entropy = log_prob_entropy(probs, acts[idx])
                if cfg.entropy_of == "inner":
                    _, entropy = log_prob_entropy(extras["inner_probs"], acts[idx])
                ratio = (logp - old_logp[idx]).exp()
                a = adv[idx]
                if cfg.norm_adv:
                    a = (a - a.mean()) / (a.std() + 1e-8)
                clipped = ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * a
                policy_loss = -torch.min(ratio * a, clipped).mean()
                v_clipped = old_v[idx] + (value - old_v[idx]).clamp(-cfg.clip, cfg.clip)
                value_loss = torch.max(
                    (value - ret[idx]) ** 2, (v_clipped - ret[idx]) ** 2
                ).mean()
                entropy_bonus = cfg.ent_coef * entropy.mean()
                loss = policy_loss - entropy_bonus + cfg.vf_coef * value_loss
                if cfg.bc_coef > 0:
                    t = target[idx]
                    log_t = t.clamp_min(LOG_EPS).log()
                    bc = (t * (log_t - probs.clamp_min(LOG_EPS).log())).sum(-1).mean()
                    loss = loss + cfg.bc_coef * bc
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                params = self.actor.parameters()
                torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm, foreach=True)
                self.optimizer.step()
                stats.append(
                    (policy_loss.item(), value_loss.item(), entropy.mean().item())
                )
        pl, vl, ent = np.mean(stats, axis=0)
        return {"policy_loss": pl, "value_loss": vl, "entropy": ent}

    # --- resume (kgrl_min.checkpoint): the state between two updates ---
    def resume_state(self) -> tuple[dict, dict]:
        """Everything that decides the rest of the run, between two updates: weights,
        optimiser, where every env is in its episode, the episode log (tensors, JSON).
        (Global generators are added by the checkpointer; the rollout buffers need not be
        saved: the next update fills them anew.)"""
        t = {f"actor.{k}": v for k, v in self.actor.state_dict().items()}
        meta = {
            "frames": self.frames,
            "envs": self.envs.snapshot(),
            "episodes_since_update": self.episodes.since_update,
            "optimizer": None,
        }
        if self.optimizer is not None:
            opt_t, meta["optimizer"] = optimizer_state("optim", self.optimizer)
            t.update(opt_t)
        t["obs"] = torch.from_numpy(self.obs.copy())
        t["ep_return"] = torch.from_numpy(self.ep_return.copy())
        t["ep_len"] = torch.from_numpy(self.ep_len.copy())
        t["episodes.returns"] = torch.tensor(self.episodes.returns, dtype=torch.float64)
        t["episodes.lengths"] = torch.tensor(self.episodes.lengths, dtype=torch.int64)
        return t, meta

    def load_resume_state(self, t: dict, meta: dict) -> None:
        """Inverse of :meth:`resume_state` (envs are replayed to where they were)."""
        load_state(
            "resume state",
            self.actor,
            {k[6:]: v for k, v in t.items() if k.startswith("actor.")},
            "this",
        )
        if self.optimizer is not None:
            load_optimizer_state("optim", self.optimizer, t, meta["optimizer"])
        try:
            obs = self.envs.restore(meta["envs"])
        except ValueError as exc:
            raise CheckpointError(f"resume state: {exc}") from exc
        if not np.array_equal(obs, t["obs"].numpy()):
            raise CheckpointError(
                "resume state: replaying the envs' episodes did not give "
                "the saved observations (another env version?)"
            )
        self.obs = obs.copy()
        self.ep_return = t["ep_return"].numpy().copy()
        self.ep_len = t["ep_len"].numpy().copy()
        self.episodes.returns = t["episodes.returns"].tolist()
        self.episodes.lengths = t["episodes.lengths"].tolist()
        self.episodes.since_update = int(meta["episodes_since_update"])
        self.frames = int(meta["frames"])

    def close(self):
        self.envs.close()


METRIC_FIELDS = [
    "update",
    "frames",
    "fps",
    "return_mean",
    "return_std",
    "episode_len",
    "episodes",
    "policy_loss",
    "value_loss",
    "entropy",
]


def train(
    env_id: str,
    method: str,
    frames: int,
    seed: int = 0,
    knowledge=None,
    cfg: PPOConfig | None = None,
    metrics_path: str | os.PathLike | None = None,
    progress: bool = True,
    actor: ActorCritic | None = None,
    actor_kwargs: dict | None = None,
    prepare_actor=None,
    stop_on_interrupt: bool = False,
    checkpoint=None,
    resume=None,
    schedule=None,
):
    """Train ``method`` on ``env_id`` for at least ``frames`` env frames (whole updates).

    Returns ``(actor, history, kset)``; ``history`` is one dict per update (the CSV rows).
    ``knowledge``: names of programs (default: the paper's set for the task) or a KnowledgeSet.
    ``actor_kwargs``: extra constructor arguments of the actor (e.g. KIAN's ``temperature``).
    ``prepare_actor(actor)``: called on the new actor before the optimiser is built.
    ``stop_on_interrupt``: a KeyboardInterrupt ends training after the last whole update instead
    of propagating (the history then ends short of ``frames``; the CLI saves the actor).
    ``checkpoint``: a :class:`kgrl_min.checkpoint.ResumeCheckpointer`, offered the state after
    every update. ``resume``: ``(tensors, meta)`` of such a checkpoint: the run continues from
    there and ends exactly as the uninterrupted run would (same weights, same rows).
    ``schedule``: a knowledge set that changes during the run
    (:mod:`kgrl_min.knowledge.schedule`; ``knowledge`` is then ignored): it is asked
    before every rollout, and a change takes effect from that rollout on.
    """
    cfg = cfg or PPOConfig(bc_coef=0.001 if method == "ppo_bc" else 0.0)
    cfg.validate()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(seed)
    np.random.seed(seed)
    n_actions = n_actions_of(env_id, cfg.actions)
    if schedule is not None:  # the set in use when the run (or its resume) starts
        kset = subset(schedule.pool, resume[1]["knowledge_now"] if resume is not None
                      else schedule.initial)
    elif isinstance(knowledge, KnowledgeSet):
        kset = knowledge
    else:
        kset = knowledge_for(env_id, knowledge, n_actions)
    actor = actor or make_actor(method, n_actions, kset.names, **(actor_kwargs or {}))
    if prepare_actor is not None:  # e.g. keys reused from another run (Fig. 4), frozen
        prepare_actor(actor)  # before PPO builds the optimiser over trainable parameters
    algo = PPO(env_id, actor, kset, cfg, seed)
    per_update = cfg.n_steps * cfg.n_envs
    n_updates = max(1, -(-frames // per_update))
    history, elapsed = [], 0.0
    if resume is not None:
        try:
            algo.load_resume_state(*resume)
        except BaseException:
            algo.close()
            raise
        restore_rng(*resume)
        history, elapsed = list(resume[1]["history"]), float(resume[1]["elapsed"])
    weighted = hasattr(actor, "knowledge_keys") or method == "a2t"
    # with a schedule, a weight column for every policy that may ever be present (empty
    # while it is absent), the set in use and, where it changed, how
    every = schedule.pool.names if schedule is not None else kset.names
    extra_fields = [f"w_{n}" for n in ["inner", *every]] if weighted else []
    set_fields = ["knowledge", "knowledge_change"] if schedule is not None else []
    metrics = MetricsCSV(metrics_path, METRIC_FIELDS + extra_fields + set_fields)
    for row in history:  # a resumed run's CSV: exactly the rows up to its checkpoint
        metrics.write(row)
    start = time.perf_counter() - elapsed

    def state():
        t, meta = algo.resume_state()
        meta.update(
            resume_family="minigrid",
            history=history,
            elapsed=time.perf_counter() - start,
        )
        if schedule is not None:
            meta["knowledge_now"] = list(algo.kset.names)
        return t, meta

    try:
        bar = tqdm(
            range(len(history), n_updates),
            desc=f"{method} {env_id}",
            unit="upd",
            disable=not progress,
            leave=False,
            initial=len(history),
            total=n_updates,
        )
        for u in bar:
            change = ""
            if schedule is not None:  # between two rollouts: the only place it changes
                want = tuple(schedule.decide(algo.frames, history, algo.kset.names))
                if want != tuple(algo.kset.names):
                    change = change_text(algo.kset.names, want)
                    change_knowledge(actor, want, change_seed(seed, u))
                    algo.set_knowledge(subset(schedule.pool, want))
            adv, ret = algo.collect()
            row = {"update": u + 1, "frames": algo.frames}
            if schedule is not None:
                row.update(knowledge="+".join(algo.kset.names), knowledge_change=change)
            losses = algo.update(adv, ret)
            # a diverged update stops the run before its row or a checkpoint is written
            what = divergence(losses, actor.named_parameters())
            if what:
                raise Diverged(f"training diverged at update {u + 1} (frames "
                               f"{algo.frames}): {what}")
            row.update(losses)
            row.update(algo.episodes.summary())
            row["episodes"] = len(algo.episodes.returns)
            row["fps"] = algo.frames / (time.perf_counter() - start)
            if extra_fields and algo.weights_sum is not None:
                now = [f"w_{n}" for n in ["inner", *algo.kset.names]]
                row.update({f: float(v) for f, v in zip(now, algo.weights_sum)})
            history.append(row)
            metrics.write(row)
            bar.set_postfix(ret=f"{row['return_mean']:.2f}", fps=f"{row['fps']:.0f}")
            if checkpoint is not None and u + 1 < n_updates:
                checkpoint.maybe_save(state)
    except KeyboardInterrupt:
        if not stop_on_interrupt:
            raise
        # the actor's weights are those of the last (possibly partial) update: still a valid
        # policy; the resume checkpoint (if any) stays at its last whole update
    finally:
        algo.close()
        metrics.close()
    return actor, history, kset


def frames_to_threshold(history, threshold: float = 0.9):
    """First ``frames`` at which the running mean return reaches ``threshold`` (None if never)."""
    for row in history:
        if row["return_mean"] >= threshold:
            return row["frames"]
    return None
