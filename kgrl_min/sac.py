"""SAC with hindsight experience replay for the Fetch tasks, in the manner of CleanRL.

Soft actor-critic (Haarnoja et al. 2018): twin Q critics with Polyak-averaged targets, a
reparameterised actor, and the entropy coefficient alpha tuned automatically toward a target
entropy of ``-d_a``. One gradient step per env step after ``learning_starts`` uniform-random
steps. Any actor of :mod:`kgrl_min.actors.continuous` plugs in: the loop only needs
``action, log_prob, extras = actor(obs, knowledge)``, and ``log_prob`` is what enters the
entropy terms, i.e. eq. 8 for KIAN (Algorithm 1, "compute the entropy-related term").

Per update, for a batch from the replay buffer:

* critic: ``y = r + gamma * (min_i Q'_i(s', a') - alpha * log pi(a'|s'))``, ``a' ~ pi(.|s')``;
  loss ``sum_i mean (Q_i(s, a) - y)^2 / 2``. Fetch episodes end only by the time limit, so
  there is no terminal state and every transition bootstraps (as SB3 does with timeouts).
* actor: ``mean(alpha * log pi(a|s) - min_i Q_i(s, a))`` with ``a ~ pi(.|s)``, through the critic
  but without gradients for the critic's weights (they would be thrown away). ``sac_bc`` adds
  ``bc_coef * ||tanh(mu(s)) - mean_j mu_gj(s)||^2`` (the BC loss of Nair et al. 2018 toward the
  knowledge programs' suggestions, without their Q-filter; averaging the squared distance over
  the programs has the same gradient as the distance to their average). KIAN with
  ``choice_gradient="expected"`` (a fidelity option) replaces ``min_i Q_i(s, a)`` by
  ``sum_e w_hat_e min_i Q_i(s, a_e)`` over its 1 + K candidate actions.
* alpha: ``-log_alpha * (log pi(a|s) + target_entropy)``.
* targets: ``Q' <- (1 - tau) Q' + tau Q``.

Batches come from the HER buffer (:mod:`kgrl_min.her`, "future" strategy, k = 4); the
knowledge programs' suggestions are recomputed on the relabelled observations. The critics
are :class:`kgrl_min.nets.TwinQ`; greedy evaluation is :func:`kgrl_min.evaluation.evaluate_policy`.

Settings (:data:`kgrl_min.configs.PRESETS`): ``paper`` is App. B (SB3-based: 3 x 512 nets, batch 2048, lr 5e-4
(Slide 4e-4), gamma 0.95, tau 0.05, buffer 1e6, auto alpha; the reference adds HER, future,
4 goals, which the paper does not mention). At about 2.5 env steps/s on a CPU core the paper's
1M steps take days, so ``tutorial`` (3 x 256, batch 256, lr 1e-3) is the CPU default of the CLI.

Speed (the update is the bottleneck, env stepping is ~1.5 ms): both critics are one batched
network (``torch.baddbmm`` over a leading axis of 2), the actor loss skips the critic's weight
gradients, Adam runs fused, the target update is one ``_foreach_lerp_``, HER sampling is numpy
over the whole batch, and torch uses 1 thread (on 2 busy cores a second thread makes such
small nets slower, not faster).
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
from tqdm import tqdm

from .actors import (
    ContinuousActor,
    KIANActor,
    change_knowledge,
    knowledge_tensor,
    make_continuous_actor,
)
from .checkpoint import (
    generator_state,
    load_optimizer_state,
    load_state,
    optimizer_state,
    restore_rng,
    set_generator_state,
)
from .configs import SACConfig, preset_config
from .evaluation import evaluate_policy
from .fetch_envs import FetchBatch, goal_obs
from .her import HerReplayBuffer
from .knowledge import KnowledgeError, KnowledgeSet, knowledge_for
from .knowledge.schedule import change_seed, change_text, subset
from .metrics import MetricsCSV
from .nets import Diverged, TwinQ, adam, adam_again, divergence
from .normalizer import RunningNormalizer


# --- the agent ----------------------------------------------------------------------------------
class SAC:
    """Owns the envs, the actor, the critics, their optimisers and the HER buffer."""

    def __init__(
        self,
        env_id: str,
        actor: ContinuousActor,
        kset: KnowledgeSet,
        cfg: SACConfig,
        seed: int = 0,
    ):
        self.env_id, self.actor, self.kset, self.cfg, self.seed = (
            env_id,
            actor,
            kset,
            cfg,
            seed,
        )
        expected = cfg.choice_gradient != "straight-through"
        if expected and not isinstance(actor, KIANActor):
            raise ValueError(
                "--sac-choice-gradient applies to KIAN (a choice among policies), not "
                f"to {type(actor).__name__}"
            )
        if cfg.weight_logits != "dot" and getattr(actor, "weight_logits", None) != (
                cfg.weight_logits):
            raise ValueError(
                "--sac-weight-logits applies to KIAN, built with the same logits, not "
                f"to {type(actor).__name__}")
        self.envs = FetchBatch(env_id, cfg.n_envs, seed)
        self.obs_dim, self.act_dim = self.envs.obs_dim, self.envs.act_dim
        if (actor.obs_dim, actor.act_dim) != (self.obs_dim, self.act_dim):
            raise ValueError(
                f"actor is for obs {actor.obs_dim} / actions {actor.act_dim}, {env_id} has {self.obs_dim} / {self.act_dim}"
            )
        self.with_knowledge = actor.uses_knowledge or cfg.bc_coef > 0
        if self.with_knowledge:
            if len(kset) == 0:
                raise KnowledgeError("this method needs a non-empty knowledge set")
            if kset.kind != "gaussian":
                raise KnowledgeError(
                    f"Fetch needs gaussian knowledge policies, got {kset.kind!r} ones"
                )
            if list(kset.names) != list(actor.knowledge_names):
                raise KnowledgeError(
                    f"knowledge set {kset.names} does not match the actor's {actor.knowledge_names}"
                )
        if actor.obs_norm is not None and not cfg.normalize:
            raise ValueError(
                "this actor normalises its inputs: train it with --sac-normalize")
        self.norm = None
        if cfg.normalize:
            actor.normalize_inputs()
            self.norm = RunningNormalizer(self.obs_dim)
            # an actor that has seen another task (transfer) goes on from its statistics
            self.norm.load_state(actor.obs_norm.stats())
        self.critic = TwinQ(self.obs_dim, self.act_dim, cfg.hidden, normalize=cfg.normalize)
        self.critic_target = TwinQ(self.obs_dim, self.act_dim, cfg.hidden,
                                   normalize=cfg.normalize)
        self._sync_norm()
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.requires_grad_(False)
        self.log_alpha = torch.full((1,), math.log(cfg.init_alpha), requires_grad=True)
        self.target_entropy = -float(self.act_dim)
        self.critic_opt = adam(self.critic.parameters(), cfg.lr)
        trainable = [p for p in actor.parameters() if p.requires_grad]
        self.actor_opt = (
            adam(trainable, cfg.lr) if actor.learns and trainable else None
        )
        self.alpha_opt = adam([self.log_alpha], cfg.lr)
        self.buffer = HerReplayBuffer(
            cfg.buffer_size,
            self.envs.horizon,
            self.obs_dim - self.envs.goal_dim,
            self.envs.goal_dim,
            self.act_dim,
            self.envs.compute_reward,
            cfg.n_sampled_goal,
            seed,
        )
        self.rng = np.random.default_rng(seed + 1)
        self.steps = 0
        self.updates = 0
        self.interrupted = (
            False  # set by train() when a KeyboardInterrupt ended it early
        )
        self._t = 0
        self._obs = None
        self._slots = None
        self._ep_return = np.zeros(cfg.n_envs)
        self.episode_returns: list[float] = []
        self.episode_success: list[float] = []
        self._stats: dict[str, list] = {}
        self._target_params = list(self.critic_target.parameters())
        self._online_params = list(self.critic.parameters())

    def set_knowledge(self, kset: KnowledgeSet) -> None:
        """Use ``kset`` from the next gradient step on (the actor has been changed to it,
        e.g. by :func:`kgrl_min.actors.change_knowledge`). The replay buffer stores no
        knowledge: every batch computes the set's means from its stored observations, so
        old transitions are read with the new set. The actor's optimiser keeps every
        remaining parameter's Adam state; the critics and alpha are not touched."""
        if list(kset.names) != list(self.actor.knowledge_names):
            raise KnowledgeError(f"knowledge set {kset.names} does not match the "
                                 f"actor's {self.actor.knowledge_names}")
        if self.with_knowledge and len(kset) == 0:
            raise KnowledgeError("this method needs a non-empty knowledge set")
        self.kset = kset
        if self.actor_opt is not None:
            self.actor_opt = adam_again(
                self.actor_opt, [p for p in self.actor.parameters() if p.requires_grad])

    def _sync_norm(self) -> None:
        """Give the actor and both critics the normaliser's current statistics."""
        if self.norm is not None:
            for net in (self.actor, self.critic, self.critic_target):
                net.obs_norm.set_stats(self.norm)

    def _update_norm(self) -> None:
        """Add the finished episodes' network inputs to the statistics: each stored
        observation with its desired goal and with the goal achieved next (HER relabels
        with achieved goals, so the critic reads those too)."""
        b = self.buffer
        o = b.obs[self._slots, :-1].reshape(-1, b.obs.shape[-1])
        for g in (b.goal[self._slots], b.ag[self._slots, 1:]):
            self.norm.update(np.concatenate([o, g.reshape(len(o), -1)], 1))
        self._sync_norm()

    def knowledge(self, obs_np):
        return (
            knowledge_tensor(self.kset, obs_np, self.act_dim)
            if self.with_knowledge
            else None
        )

    @torch.no_grad()
    def act(self, obs_np: np.ndarray, greedy: bool = False) -> np.ndarray:
        know = self.knowledge(obs_np)
        a, _, _ = self.actor(
            torch.from_numpy(obs_np),
            know if self.actor.uses_knowledge else None,
            greedy,
        )
        return a.numpy()

    def _log(self, **values):
        for k, v in values.items():
            self._stats.setdefault(k, []).append(v)

    def update(self) -> None:
        """One gradient step of the critics, the actor and alpha on a HER batch."""
        cfg = self.cfg
        b = self.buffer.sample(cfg.batch_size)
        obs, next_obs = torch.from_numpy(b["obs"]), torch.from_numpy(b["next_obs"])
        action, reward = torch.from_numpy(b["action"]), torch.from_numpy(b["reward"])
        if self.with_knowledge:
            # obs and next_obs in one call: one pass of the programs over the batch
            both = self.knowledge(np.concatenate([b["obs"], b["next_obs"]]))
            know, next_know = both[: cfg.batch_size], both[cfg.batch_size:]
        else:
            know = next_know = None
        uses = self.actor.uses_knowledge
        alpha = self.log_alpha.detach().exp()

        with torch.no_grad():
            next_a, next_logp, _ = self.actor(next_obs, next_know if uses else None)
            next_q = self.critic_target(next_obs, next_a).min(0).values
            next_q = next_q - alpha * next_logp
            target = reward + cfg.gamma * next_q  # no terminal states in Fetch
        q = self.critic(obs, action)
        critic_loss = 0.5 * ((q - target) ** 2).mean(1).sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        a, logp, extras = self.actor(obs, know if uses else None)
        if cfg.choice_gradient == "expected":
            # E_e[Q(s, a_e)] under w_hat, exactly: every candidate scored by the critic
            cand = extras["candidates"]  # (B, 1+K, d_a)
            n = cand.shape[1]
            q_all = self.critic(
                obs.repeat_interleave(n, 0), cand.reshape(-1, self.act_dim),
                detach_params=True,
            ).min(0).values.view(-1, n)
            q_pi = (extras["w_hat"] * q_all).sum(1)
        elif cfg.choice_gradient == "detached-inner":
            # the choice's Q sees the inner action as a constant (its gradient reaches
            # the weights only); the inner policy learns from its own SAC loss
            cand = extras["candidates"]
            cand = torch.cat([cand[:, :1].detach(), cand[:, 1:]], dim=1)
            a_det = (extras["choice_onehot"][..., None] * cand).sum(1)
            q_pi = self.critic(obs, a_det, detach_params=True).min(0).values
            q_in = self.critic(obs, extras["candidates"][:, 0],
                               detach_params=True).min(0).values
            inner_loss = (alpha * extras["inner_log_prob"] - q_in).mean()
        else:
            q_pi = self.critic(obs, a, detach_params=True).min(0).values
        actor_loss = (alpha * logp - q_pi).mean()
        if cfg.choice_gradient == "detached-inner":
            actor_loss = actor_loss + inner_loss
        if cfg.bc_coef > 0:
            pred = extras.get("mean_action", a)
            bc = ((pred - know.mean(dim=1)) ** 2).sum(-1).mean()
            actor_loss = actor_loss + cfg.bc_coef * bc
            self._log(bc_loss=bc.item())
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()

        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()

        with torch.no_grad():
            torch._foreach_lerp_(self._target_params, self._online_params, cfg.tau)
        self.updates += 1
        losses = {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(),
                  "entropy": -logp.mean().item()}
        what = divergence(losses, ())  # the weights: once per batch of episodes (train)
        if what:
            raise Diverged(f"training diverged at update {self.updates} (frames "
                           f"{self.steps}): {what}")
        self._log(**losses)
        if "w_hat" in extras:
            self._log(w_hat=extras["w_hat"].detach().mean(0).numpy())

    def step(self) -> bool:
        """One env step of every env (plus its gradient steps); True when the episodes ended."""
        cfg = self.cfg
        if self._obs is None or self._t == self.envs.horizon:
            self._obs = self.envs.reset()
            self._slots = self.buffer.start_episodes(cfg.n_envs)
            self._t = 0
            self._ep_return[:] = 0.0
        flat = goal_obs(self._obs)
        if self.actor.learns and self.steps < cfg.learning_starts:
            action = self.rng.uniform(-1.0, 1.0, (cfg.n_envs, self.act_dim)).astype(
                np.float32
            )
        else:
            action = self.act(flat)
            if cfg.random_eps > 0 and self.actor.learns:
                # drawn only when asked for: runs without it keep their bits
                swap = self.rng.uniform(size=cfg.n_envs) < cfg.random_eps
                uniform = self.rng.uniform(-1.0, 1.0, action.shape).astype(np.float32)
                action = np.where(swap[:, None], uniform, action)
        self.buffer.store(self._slots, self._t, self._obs, action)
        self._obs, reward, trunc, success = self.envs.step(action)
        self._ep_return += reward
        self._t += 1
        self.steps += cfg.n_envs
        ended = bool(trunc.all()) or self._t == self.envs.horizon
        if ended:
            self._t = self.envs.horizon
            self.buffer.finish(self._slots, self._obs)
            if self.norm is not None:
                self._update_norm()
            self.episode_returns.extend(self._ep_return.tolist())
            self.episode_success.extend(success.tolist())
        if (
            self.actor_opt is not None
            and self.steps >= cfg.learning_starts
            and self.buffer.n_transitions > 0
            and (self.steps // cfg.n_envs) % cfg.train_every == 0  # locksteps so far
        ):
            for _ in range(cfg.n_envs * cfg.gradient_steps):
                self.update()
        return ended

    def run(self, n_steps: int) -> None:
        """At least ``n_steps`` env steps (used by benchmarks to time a stretch of training)."""
        target = self.steps + n_steps
        while self.steps < target:
            self.step()

    def pop_stats(self) -> dict:
        out = {}
        for k, v in self._stats.items():
            if k == "w_hat":
                mean = np.mean(v, axis=0)
                out.update(
                    {
                        f"w_{n}": float(x)
                        for n, x in zip(["inner", *self.actor.knowledge_names], mean)
                    }
                )
            else:
                out[k] = float(np.mean(v))
        self._stats = {}
        out["alpha"] = float(self.log_alpha.detach().exp())
        return out

    # --- resume (kgrl_min.checkpoint): the state after a batch of episodes ended ---
    def resume_state(self) -> tuple[dict, dict]:
        """Everything that decides the rest of the run, between two batches of episodes:
        weights of actor, critic and target critic, alpha, the three optimisers, the replay
        buffer (every stored transition) with its generator, the exploration generator, the
        envs' generators and the episode log (tensors, JSON)."""
        if self._t != self.envs.horizon and self._obs is not None:
            raise RuntimeError("SAC state is whole only between batches of episodes")
        t = self.state_tensors()
        t.update(
            {
                f"critic_target.{k}": v
                for k, v in self.critic_target.state_dict().items()
            }
        )
        meta = {
            "steps": self.steps,
            "updates": self.updates,
            "started": self._obs is not None,
            "rng": generator_state(self.rng),
            "envs": self.envs.snapshot(),
            "optimizers": {},
        }
        for name, opt in self._optimizers().items():
            opt_t, meta["optimizers"][name] = optimizer_state(f"optim.{name}", opt)
            t.update(opt_t)
        buf_t, meta["buffer"] = self.buffer.resume_state()
        t.update(buf_t)
        t["episode_returns"] = torch.tensor(self.episode_returns, dtype=torch.float64)
        t["episode_success"] = torch.tensor(self.episode_success, dtype=torch.float64)
        return t, meta

    def load_resume_state(self, t: dict, meta: dict) -> None:
        def part(prefix):
            return {k[len(prefix) :]: v for k, v in t.items() if k.startswith(prefix)}

        load_state("resume state", self.actor, part("actor."), "this")
        load_state("resume state", self.critic, part("critic."), "critic")
        load_state("resume state", self.critic_target, part("critic_target."), "critic")
        if self.norm is not None:  # the statistics travel in the actor's buffers
            self.norm.load_state(self.actor.obs_norm.stats())
        with torch.no_grad():
            self.log_alpha.copy_(t["log_alpha"])
        for name, opt in self._optimizers().items():
            load_optimizer_state(f"optim.{name}", opt, t, meta["optimizers"][name])
        self.buffer.load_resume_state(t, meta["buffer"])
        set_generator_state(self.rng, meta["rng"])
        self.envs.restore(meta["envs"])
        self.steps, self.updates = int(meta["steps"]), int(meta["updates"])
        if meta[
            "started"
        ]:  # the next step resets the envs, as after any finished batch
            self._obs, self._t = {}, self.envs.horizon
        self.episode_returns = t["episode_returns"].tolist()
        self.episode_success = t["episode_success"].tolist()

    def _optimizers(self) -> dict:
        opts = {"critic": self.critic_opt, "alpha": self.alpha_opt}
        if self.actor_opt is not None:
            opts["actor"] = self.actor_opt
        return opts

    def named_weights(self):
        """(name, tensor) of every trained weight: actor, critics, log alpha."""
        yield from self.actor.named_parameters(prefix="actor")
        yield from self.critic.named_parameters(prefix="critic")
        yield "log_alpha", self.log_alpha

    def state_tensors(self) -> dict:
        t = {f"actor.{k}": v for k, v in self.actor.state_dict().items()}
        t.update({f"critic.{k}": v for k, v in self.critic.state_dict().items()})
        t["log_alpha"] = self.log_alpha.detach()
        return t

    def close(self) -> None:
        self.envs.close()


# --- training -----------------------------------------------------------------------------------
METRIC_FIELDS = [
    "frames",
    "episodes",
    "fps",
    "return_mean",
    "success_rate",
    "eval_return_mean",
    "eval_success_rate",
    "critic_loss",
    "actor_loss",
    "bc_loss",
    "entropy",
    "alpha",
    "updates",
]


def train(
    env_id: str,
    method: str,
    frames: int,
    seed: int = 0,
    knowledge=None,
    cfg: SACConfig | None = None,
    metrics_path=None,
    progress: bool = True,
    window: int = 10,
    stop_on_interrupt: bool = False,
    checkpoint=None,
    resume=None,
    actor_kwargs=None,
    schedule=None,
):
    """Train ``method`` on a Fetch task for at least ``frames`` env steps (whole episodes).

    Returns ``(agent, history, kset)``; ``history`` has one dict per finished batch of episodes
    (the CSV rows): the running mean return and success over the last ``window`` training
    episodes, and, every ``cfg.eval_every`` steps and at the end, greedy evaluation numbers.
    ``stop_on_interrupt``: a KeyboardInterrupt ends training early instead of propagating, and
    ``agent.interrupted`` says so (the CLI then saves the agent).
    ``checkpoint``: a :class:`kgrl_min.checkpoint.ResumeCheckpointer`, offered the state after
    every batch of episodes. ``resume``: ``(tensors, meta)`` of such a checkpoint: the run
    continues from there and ends exactly as the uninterrupted run would.
    ``schedule``: a knowledge set that changes during the run
    (:mod:`kgrl_min.knowledge.schedule`; ``knowledge`` is then ignored), asked after
    every batch of episodes (between gradient steps).
    """
    cfg = cfg or preset_config("paper", env_id, method)
    cfg.validate()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(seed)
    if schedule is not None:  # the set in use when the run (or its resume) starts
        kset = subset(schedule.pool, resume[1]["knowledge_now"] if resume is not None
                      else schedule.initial)
    elif isinstance(knowledge, KnowledgeSet):
        kset = knowledge
    else:
        kset = knowledge_for(env_id, knowledge)
    probe = FetchBatch(env_id, 1, seed)
    obs_dim, act_dim = probe.obs_dim, probe.act_dim
    probe.close()
    stds = kset.stds.tolist() if len(kset) else ()
    kwargs = dict(actor_kwargs or {})
    if cfg.weight_logits != "dot":  # a KIAN option (SAC refuses it for others)
        kwargs["weight_logits"] = cfg.weight_logits
    actor = make_continuous_actor(
        method, obs_dim, act_dim, kset.names, stds, hidden=cfg.hidden, **kwargs,
    )
    agent = SAC(env_id, actor, kset, cfg, seed)
    eval_envs = FetchBatch(env_id, max(1, min(10, cfg.eval_episodes)), seed + 10_000)
    weighted = method in ("kian", "kian_naive", "a2t")
    every = schedule.pool.names if schedule is not None else kset.names
    extra = [f"w_{n}" for n in ["inner", *every]] if weighted else []
    if schedule is not None:
        extra += ["knowledge", "knowledge_change"]
    history, elapsed, next_eval = [], 0.0, cfg.eval_every
    if resume is not None:
        tensors, meta = resume
        try:
            agent.load_resume_state(tensors, meta)
            eval_envs.restore(meta["eval_envs"])
        except BaseException:
            agent.close()
            eval_envs.close()
            raise
        restore_rng(tensors, meta)
        history, elapsed = list(meta["history"]), float(meta["elapsed"])
        next_eval = int(meta["next_eval"])
    metrics = MetricsCSV(metrics_path, METRIC_FIELDS + extra)
    for row in history:  # a resumed run's CSV: exactly the rows up to its checkpoint
        metrics.write(row)
    start = time.perf_counter() - elapsed

    def state():
        t, meta = agent.resume_state()
        meta.update(
            resume_family="fetch",
            history=history,
            next_eval=next_eval,
            eval_envs=eval_envs.snapshot(),
            elapsed=time.perf_counter() - start,
        )
        if schedule is not None:
            meta["knowledge_now"] = list(agent.kset.names)
        return t, meta

    bar = tqdm(
        total=frames,
        desc=f"{method} {env_id}",
        unit="step",
        disable=not progress,
        leave=False,
        initial=agent.steps,
    )
    done = bool(history) and history[-1]["frames"] >= frames
    boundary, change = True, ""  # at a row boundary: where the knowledge set may change
    try:
        # whole batches of episodes, the last one reaching ``frames``: however small
        # ``frames``, a run ends with a row (and a saved agent)
        while not done:
            if boundary and schedule is not None:
                want = tuple(schedule.decide(agent.steps, history, agent.kset.names))
                if want != tuple(agent.kset.names):
                    change = change_text(agent.kset.names, want)
                    new = subset(schedule.pool, want)
                    change_knowledge(actor, want, change_seed(seed, len(history)),
                                     stds=new.stds.tolist())
                    agent.set_knowledge(new)
            boundary = False
            before = agent.steps
            ended = agent.step()
            bar.update(agent.steps - before)
            if not ended:
                continue
            r, s = agent.episode_returns[-window:], agent.episode_success[-window:]
            row = {
                "frames": agent.steps,
                "episodes": len(agent.episode_returns),
                "fps": agent.steps / (time.perf_counter() - start),
                "return_mean": float(np.mean(r)),
                "success_rate": float(np.mean(s)),
                "updates": agent.updates,
            }
            row.update(agent.pop_stats())
            if schedule is not None:
                row.update(knowledge="+".join(agent.kset.names), knowledge_change=change)
                change = ""
            # before the row and any checkpoint: a diverged agent is never saved
            what = divergence({}, agent.named_weights())
            if what:
                raise Diverged(f"training diverged by update {agent.updates} (frames "
                               f"{agent.steps}): {what}")
            done = agent.steps >= frames
            if done or (cfg.eval_every > 0 and agent.steps >= next_eval):
                er, es = evaluate_policy(
                    actor, agent.kset, eval_envs, cfg.eval_episodes, greedy=True
                )
                row.update(
                    eval_return_mean=float(er.mean()),
                    eval_success_rate=float(es.mean()),
                )
                while cfg.eval_every > 0 and next_eval <= agent.steps:
                    next_eval += cfg.eval_every
            history.append(row)
            metrics.write(row)
            boundary = True
            bar.set_postfix(succ=f"{row['success_rate']:.2f}", fps=f"{row['fps']:.0f}")
            if checkpoint is not None and not done:
                checkpoint.maybe_save(state)
    except KeyboardInterrupt:
        if not stop_on_interrupt:
            raise
        # Ctrl-C (or SIGTERM through the CLI) on a long run: keep what was learned for the
        # caller to save. The unfinished episode is dropped (the buffer never marks it valid).
        agent.interrupted = True
    finally:
        bar.close()
        agent.close()
        eval_envs.close()
        metrics.close()
    return agent, history, agent.kset


def first_frames_at(history, key: str = "eval_success_rate", threshold: float = 0.9):
    """First ``frames`` at which ``history[key]`` reaches ``threshold`` (None if never)."""
    for row in history:
        v = row.get(key)
        if v is not None and v != "" and float(v) >= threshold:
            return row["frames"]
    return None
