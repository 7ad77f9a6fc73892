"""DDPG, TRPO and PPO on the crawl task, as the paper's step-based baselines (Fig. 3).

Built on stable-baselines3 (PPO, DDPG) and sb3-contrib (TRPO), through the gymnasium
adapter in `env.py`. What the paper fixes ("Comparison with baselines"):

* the policy is linear and bounded by tanh, tanh(W F + b), on the 13 mechanosensors,
  with the 16 feedback terms (f_cos, f_sin of 8 oscillators) as the action;
* one "epoch" is one 50 s episode (5000 control steps of 0.01 s); 500 of them;
* discount 0.99, Adam;
* DDPG: the action-value net feeds the 13 sensors through a 7-unit tanh layer, then
  concatenates the 16 actions and has one more tanh hidden layer (its size is not
  given: 7, as for the value nets of TRPO and PPO); Ornstein-Uhlenbeck noise with
  sigma 0.4 and theta 0.15; a replay buffer of 1e5; updates from 1e4 stored steps;
* TRPO and PPO: the same policy as the mean of a Gaussian whose standard deviation
  is learned ("adjusted automatically"); a value net with one hidden layer of 7 tanh
  units.

Everything else is the library's default, recorded in config.json. A run writes the
trainer's run-folder format (config.json, metrics.csv with one row per episode,
best.npz, mu.npz = the final policy, report.json), so `sensecpg plot` and
`sensecpg report` draw the baselines beside PGPE. The policy's weights are the
`tanh-linear` controller's parameters: the evaluation runs on the engine like any
other controller.

Checkpoints (sb3_model.zip, and for DDPG sb3_replay_buffer.pkl) are written every
`checkpoint_every` episodes; `--resume` continues from the last one. Unlike PGPE's,
a resumed baseline is not bit-identical to an uninterrupted one: the library does
not save its random generators' states.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import time
from typing import Callable

import numpy as np

from sensecpg_mj.baselines.env import MISSING_EXTRA, make_env
from sensecpg_mj.controllers import make_controller
from sensecpg_mj.task import EVAL_SECONDS, task_spec
from sensecpg_mj.training.run import RunError, RunFolder, prepare_folder, summary_line, versions

__all__ = ["ALGOS", "BaselineSettings", "train_baseline", "policy_theta", "HIDDEN"]

ALGOS = ("ppo", "trpo", "ddpg")
HIDDEN = 7  # the paper's 7-unit layers
EPISODES = 500  # "All controllers were trained for 500 epochs"; one epoch = one 50 s episode
GAMMA = 0.99
OU_SIGMA, OU_THETA = 0.4, 0.15
BUFFER_SIZE, LEARNING_STARTS = 100_000, 10_000
MODEL_FILE, BUFFER_FILE, STATE_FILE = "sb3_model.zip", "sb3_replay_buffer.pkl", "sb3_state.json"


@dataclasses.dataclass
class BaselineSettings:
    """What `sensecpg baseline` takes."""

    algo: str
    epochs: int = EPISODES
    seed: int = 0
    out: str | None = None
    task: str = "crawl"
    resume: bool = False
    force: bool = False
    evaluate: bool = True
    checkpoint_every: int = 10
    episode_seconds: float | None = None
    torch_threads: int = 1


def default_out(algo: str, seed: int, task: str = "crawl") -> pathlib.Path:
    return pathlib.Path("runs") / f"{task}-{algo}" / f"seed{seed}"


def _imports():
    try:
        import stable_baselines3 as sb3  # noqa: F401
        import sb3_contrib  # noqa: F401
        import torch  # noqa: F401
    except ImportError as e:
        raise ImportError(f"{MISSING_EXTRA} ({e})") from None


def _policies():
    """The paper's policy and critic as stable-baselines3 policy classes."""
    import torch as th
    from torch import nn
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.td3.policies import TD3Policy

    class TanhMeanPolicy(ActorCriticPolicy):
        """PPO/TRPO: the Gaussian's mean is tanh(W F + b) (net_arch pi=[] makes W F + b)."""

        def _get_action_dist_from_latent(self, latent_pi):
            assert isinstance(self.action_dist, DiagGaussianDistribution)
            return self.action_dist.proba_distribution(th.tanh(self.action_net(latent_pi)), self.log_std)

    class PaperQ(nn.Module):
        """Q(F, a): tanh(L1 F) (7 units), concatenated with a, one tanh hidden layer, linear out."""

        def __init__(self, obs_dim: int, act_dim: int, hidden: int):
            super().__init__()
            self.obs_dim = obs_dim
            self.inp = nn.Linear(obs_dim, HIDDEN)
            self.hidden = nn.Linear(HIDDEN + act_dim, hidden)
            self.out = nn.Linear(hidden, 1)

        def forward(self, x):  # x = [features, actions], as ContinuousCritic concatenates them
            f, a = x[:, : self.obs_dim], x[:, self.obs_dim :]
            h = th.tanh(self.inp(f))
            return self.out(th.tanh(self.hidden(th.cat([h, a], dim=1))))

    class PaperDDPGPolicy(TD3Policy):
        def make_critic(self, features_extractor=None):
            critic = super().make_critic(features_extractor)
            obs_dim = critic.features_dim if hasattr(critic, "features_dim") else self.observation_space.shape[0]
            act_dim = self.action_space.shape[0]
            nets = []
            for i in range(critic.n_critics):
                q = PaperQ(obs_dim, act_dim, HIDDEN).to(self.device)
                setattr(critic, f"qf{i}", q)  # replaces the library's MLP
                nets.append(q)
            critic.q_networks = nets
            return critic

    return TanhMeanPolicy, PaperDDPGPolicy


def _make_model(algo: str, env, seed: int):
    from torch import nn
    from stable_baselines3 import DDPG, PPO
    from stable_baselines3.common.noise import OrnsteinUhlenbeckActionNoise
    from sb3_contrib import TRPO

    tanh_mean, ddpg_policy = _policies()
    if algo in ("ppo", "trpo"):
        cls = PPO if algo == "ppo" else TRPO
        return cls(
            tanh_mean,
            env,
            gamma=GAMMA,
            seed=seed,
            verbose=0,
            device="cpu",
            policy_kwargs=dict(net_arch=dict(pi=[], vf=[HIDDEN]), activation_fn=nn.Tanh),
        )
    n = env.action_space.shape[0]
    noise = OrnsteinUhlenbeckActionNoise(mean=np.zeros(n), sigma=OU_SIGMA * np.ones(n), theta=OU_THETA, dt=1e-2)
    return DDPG(
        ddpg_policy,
        env,
        gamma=GAMMA,
        seed=seed,
        verbose=0,
        device="cpu",
        buffer_size=BUFFER_SIZE,
        learning_starts=LEARNING_STARTS,
        action_noise=noise,
        policy_kwargs=dict(net_arch=dict(pi=[], qf=[HIDDEN]), activation_fn=nn.Tanh),
    )


def _load_model(algo: str, path: pathlib.Path, env):
    from stable_baselines3 import DDPG, PPO
    from sb3_contrib import TRPO

    tanh_mean, ddpg_policy = _policies()
    cls = {"ppo": PPO, "trpo": TRPO, "ddpg": DDPG}[algo]
    custom = {"policy_class": tanh_mean if algo != "ddpg" else ddpg_policy}
    return cls.load(path, env=env, device="cpu", custom_objects=custom)


def policy_theta(model, algo: str) -> tuple[np.ndarray, np.ndarray]:
    """(W, b) of the deterministic policy tanh(W F + b)."""
    if algo == "ddpg":
        lin = model.actor.mu[0]
    else:
        lin = model.policy.action_net
    return lin.weight.detach().cpu().numpy().astype(float), lin.bias.detach().cpu().numpy().astype(float)


def _noise_scale(model, algo: str) -> float:
    if algo == "ddpg":
        return OU_SIGMA
    return float(np.exp(model.policy.log_std.detach().cpu().numpy()).mean())


def _hyperparameters(model, algo: str) -> dict:
    keys = [
        "learning_rate",
        "gamma",
        "n_steps",
        "batch_size",
        "n_epochs",
        "gae_lambda",
        "clip_range",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "target_kl",
        "cg_max_steps",
        "n_critic_updates",
        "buffer_size",
        "learning_starts",
        "tau",
        "train_freq",
        "gradient_steps",
    ]
    out = {}
    for k in keys:
        if hasattr(model, k):
            v = getattr(model, k)
            if callable(v):
                try:
                    v = v(1.0)
                except TypeError:
                    v = repr(v)
            if hasattr(v, "_asdict"):
                v = {kk: (vv.value if hasattr(vv, "value") else vv) for kk, vv in v._asdict().items()}
            out[k] = v if isinstance(v, (int, float, str, dict, type(None))) else repr(v)
    out["policy"] = "tanh(W F + b)"
    out["optimizer"] = "Adam"
    if algo == "ddpg":
        out["action_noise"] = {"kind": "Ornstein-Uhlenbeck", "sigma": OU_SIGMA, "theta": OU_THETA, "dt": 0.01}
        out["critic"] = f"tanh(L({HIDDEN})) of F, concat action, tanh({HIDDEN}), linear"
    else:
        out["value_net"] = f"tanh({HIDDEN}), linear"
    return out


def train_baseline(s: BaselineSettings, progress: bool = True, log: Callable[[str], None] = print) -> RunFolder:
    """Train one baseline run; returns its folder (the same format as PGPE's)."""
    _check_settings(s)
    _imports()
    import torch

    torch.set_num_threads(s.torch_threads)
    spec = task_spec(s.task, time_limit=s.episode_seconds)
    controller = make_controller("tanh-linear", spec)
    run = RunFolder(s.out or default_out(s.algo, s.seed, s.task))
    task_kwargs = {"time_limit": spec.time_limit} if s.episode_seconds is not None else None
    env = make_env(s.task, seed=s.seed, task_kwargs=task_kwargs)
    try:
        config, model, done, best = _open(s, run, env, spec, log)
        run.write_config(config)
        episodes = _learn(s, run, model, controller, spec, config["epochs"], done, best, progress)
    finally:
        env.close()
    w, b = policy_theta(model, s.algo)
    theta = controller.flatten({"W": w, "b": b})
    run.save_params("mu.npz", theta, episodes, controller.unflatten(theta))
    if s.evaluate:
        from sensecpg_mj.training.evaluate import evaluate

        log(summary_line(run, evaluate(run, threads=1)))
    return run


def _check_settings(s: BaselineSettings) -> None:
    if s.algo not in ALGOS:
        raise ValueError(f"unknown baseline {s.algo!r}; choose one of {', '.join(ALGOS)}")
    if isinstance(s.epochs, bool) or not isinstance(s.epochs, int) or s.epochs < 1:
        raise ValueError(f"--epochs must be a positive integer, got {s.epochs!r}")
    if s.checkpoint_every < 1:
        raise ValueError(f"--checkpoint-every must be a positive integer, got {s.checkpoint_every!r}")


def _open(s: BaselineSettings, run: RunFolder, env, spec, log) -> tuple[dict, object, int, float]:
    """(config, model, episodes done, best return) of the run to train: a new one, or with
    --resume the one in the folder, which must be a run of the same algorithm and task."""
    if s.resume and not (run.exists() and run.file(MODEL_FILE).exists()):
        raise RunError(f"--resume: {run.path} holds no {s.algo} checkpoint ({MODEL_FILE}) to resume")
    prepare_folder(run, resume=s.resume, force=s.force, extra=(MODEL_FILE,))
    if not s.resume:
        run.clear()
        for f in (MODEL_FILE, BUFFER_FILE, STATE_FILE):
            run.file(f).unlink(missing_ok=True)
        model = _make_model(s.algo, env, s.seed)
        return _new_config(s, spec, model), model, 0, -math.inf
    config = run.read_config()
    if config.get("baseline", {}).get("algo") != s.algo or config["task"]["name"] != s.task:
        raise RunError(f"--resume: the run in {run.path} is not a {s.task}-{s.algo} run; start a new one with --force")
    try:
        state = json.loads(run.file(STATE_FILE).read_text())
        model = _load_model(s.algo, run.file(MODEL_FILE), env)
        if s.algo == "ddpg" and run.file(BUFFER_FILE).exists():
            model.load_replay_buffer(run.file(BUFFER_FILE))
        done, best = int(state["episodes"]), float(state["best"])
    except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError, RuntimeError) as e:
        raise RunError(
            f"--resume: the checkpoint in {run.path} is corrupt ({type(e).__name__}: {e}); start again with --force"
        ) from None
    run.truncate_metrics(done)
    config["epochs"] = max(s.epochs, config["epochs"])
    log(f"resuming {run.path} at episode {done} of {config['epochs']}")
    return config, model, done, best


def _new_config(s: BaselineSettings, spec, model) -> dict:
    """config.json of a new baseline run: the preset-like row, the task, and every hyperparameter."""
    import stable_baselines3
    import torch

    return {
        "preset": {
            "name": f"{s.task}-{s.algo}",
            "task": s.task,
            "controller": "tanh-linear",
            "epochs": s.epochs,
            "description": f"Fig. 3: {s.algo.upper()} (step-based RL baseline), one 50 s episode an epoch",
            "eval_seconds": EVAL_SECONDS,
        },
        "task": spec.to_dict(),
        "controller": "tanh-linear",
        "epochs": s.epochs,
        "seed": s.seed,
        "baseline": {
            "algo": s.algo,
            "library": "stable-baselines3" + (" + sb3-contrib" if s.algo == "trpo" else ""),
            "steps_per_epoch": spec.n_control_steps,
            **_hyperparameters(model, s.algo),
        },
        "versions": versions(stable_baselines3=stable_baselines3.__version__, torch=torch.__version__),
    }


def _learn(s: BaselineSettings, run: RunFolder, model, controller, spec, epochs, done, best, progress) -> int:
    """Train from episode `done` to `epochs`, logging and checkpointing each episode; the
    episodes done. Ctrl-C (or SIGTERM) stops with the last checkpoint kept."""
    from stable_baselines3.common.callbacks import BaseCallback

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=epochs, initial=done, desc=f"{s.task}-{s.algo}", unit="episode", dynamic_ncols=True)

    class Episodes(BaseCallback):
        """One metrics row per finished episode; best.npz and the checkpoint as they come."""

        def __init__(self):
            super().__init__()
            self.done, self.best, self.t0 = done, best, time.perf_counter()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self._episode(float(info["episode"]["r"]))
                    if self.done >= epochs:
                        return False
            return True

        def _episode(self, ret: float) -> None:
            self.done += 1
            w, b = policy_theta(self.model, s.algo)
            theta = controller.flatten({"W": w, "b": b})
            if ret > self.best:
                self.best = ret
                run.save_best(theta, ret, self.done, controller.unflatten(theta))
            now = time.perf_counter()
            row = {"epoch": self.done, "mean": ret, "max": ret, "best": self.best}
            row.update(sigma_mean=_noise_scale(self.model, s.algo), seconds=now - self.t0, diverged=0)
            run.append_metrics(row)
            self.t0 = now
            if self.done % s.checkpoint_every == 0 or self.done >= epochs:
                _checkpoint(s.algo, run, self.model, self.done, self.best)
            if bar is not None:
                bar.set_postfix(reward=f"{ret:.3f}", best=f"{self.best:.3f}", refresh=False)
                bar.update(1)

    cb = Episodes()
    try:
        if done < epochs:
            steps = (epochs - done) * spec.n_control_steps + 1
            model.learn(total_timesteps=steps, callback=cb, reset_num_timesteps=not s.resume)
    except KeyboardInterrupt:
        from sensecpg_mj.training.trainer import Interrupted

        raise Interrupted(run, cb.done, command="baseline") from None
    finally:
        if bar is not None:
            bar.close()
    return cb.done


def _checkpoint(algo: str, run: RunFolder, model, episodes: int, best: float) -> None:
    model.save(run.file(MODEL_FILE))
    if algo == "ddpg":
        model.save_replay_buffer(run.file(BUFFER_FILE))
    run.write_json(STATE_FILE, {"episodes": episodes, "best": best})
