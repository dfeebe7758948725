"""A batched vector env: n environments grouped into as many worker processes as cores, one round trip a step.

Gymnasium's `AsyncVectorEnv` keeps one process per environment and a pipe round trip to each every step. With
CableSearch-v0's ~0.6 ms frame and more environments than cores, that lock-step exchange between 8 processes on
2 cores costs about as much as the frames themselves (experiments/bench/bench_env.py). Here each worker steps
its group of environments in turn and answers once; observations come back through shared memory, rewards,
flags and info dicts through the pipe. Autoreset (all three `AutoresetMode`s), seeding, `reset_mask`, infos and
`call` / `get_attr` / `set_attr` follow `SyncVectorEnv` / `AsyncVectorEnv` of the installed Gymnasium, so a
batched run gives the same per-environment results as those for the same seeds and actions.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import multiprocessing.connection as mp_connection
import os
import traceback
from collections.abc import Callable, Sequence
from copy import deepcopy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.spaces import Box
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import (
    CloudpickleWrapper,
    batch_space,
    create_shared_memory,
    iterate,
    read_from_shared_memory,
    write_to_shared_memory,
)

from auvsim.procs import die_with_parent, ignore_sigint


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


class _InfoBatcher(VectorEnv):
    """Only for `VectorEnv._add_info` (Gymnasium's rule for batching infos), run inside the workers."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs


def merge_infos(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Batched infos of disjoint, ordered groups of environments as one: what `_add_info` over all would give.

    `_add_info` sizes a key's array by the first environment that reports it; the groups are contiguous and
    ordered, so that is the first part holding the key, whose dtype the later parts are cast into.
    """
    out: dict[str, Any] = {}
    for part in parts:
        for key, value in part.items():
            if f"_{key}" not in part:  # a mask: handled with its key
                continue
            mask = part[f"_{key}"]
            if key not in out:
                out[key], out[f"_{key}"] = value, mask.copy()
            elif isinstance(value, dict):
                out[key] = merge_infos([out[key], value])
                out[f"_{key}"] = out[f"_{key}"] | mask
            else:
                out[key][mask] = value[mask]
                out[f"_{key}"] = out[f"_{key}"] | mask
    return out


def _step_one(env: gym.Env, action: Any, mode: AutoresetMode, autoreset: bool) -> tuple:
    """One environment's step under `mode`, exactly as Gymnasium's async worker does it."""
    if mode == AutoresetMode.NEXT_STEP:
        if autoreset:
            obs, info = env.reset()
            return obs, 0.0, False, False, info
        return env.step(action)
    if mode == AutoresetMode.SAME_STEP:
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            reset_obs, reset_info = env.reset()
            info = {"final_info": info, "final_obs": obs, **reset_info}
            obs = reset_obs
        return obs, reward, terminated, truncated, info
    if autoreset:
        raise RuntimeError("AutoresetMode.DISABLED: step() on an ended environment; reset it (options reset_mask)")
    return env.step(action)


def _worker(
    first: int,
    env_fns: CloudpickleWrapper,
    pipe: Any,
    parent_pipe: Any,
    obs_buffer: Any,
    obs_space: gym.Space,
    mode: AutoresetMode,
    owner_pid: int,
    n_envs: int,
) -> None:
    """Serve one group of environments (global indices first, first + 1, ...) until "close"."""
    die_with_parent(owner_pid)  # a worker left behind holds a core and a MuJoCo model nobody steps
    ignore_sigint()  # Ctrl-C is the parent's to handle: it closes the workers
    parent_pipe.close()
    envs: list[gym.Env] = []
    batcher = _InfoBatcher(n_envs)
    try:
        envs = [fn() for fn in env_fns.fn]
        autoreset = [False] * len(envs)
        pipe.send(((envs[0].observation_space, envs[0].action_space), True))
        while True:
            command, data = pipe.recv()
            try:
                if command == "reset":
                    seeds, options, mask = data
                    infos: dict[str, Any] = {}
                    for k, env in enumerate(envs):
                        if mask[k]:
                            obs, info = env.reset(seed=seeds[k], options=options)
                            write_to_shared_memory(obs_space, first + k, obs, obs_buffer)
                            autoreset[k] = False
                            infos = batcher._add_info(infos, info, first + k)
                    pipe.send((infos, True))
                elif command == "step":
                    flags = np.zeros((3, len(envs)))  # reward, terminated, truncated
                    infos = {}
                    for k, (env, action) in enumerate(zip(envs, data, strict=True)):
                        obs, reward, terminated, truncated, info = _step_one(env, action, mode, autoreset[k])
                        write_to_shared_memory(obs_space, first + k, obs, obs_buffer)
                        autoreset[k] = bool(terminated or truncated)
                        flags[:, k] = reward, terminated, truncated
                        infos = batcher._add_info(infos, info, first + k)
                    pipe.send(((flags, infos), True))
                elif command == "call":
                    name, args, kwargs = data
                    res = []
                    for env in envs:
                        attr = env.get_wrapper_attr(name)
                        res.append(attr(*args, **kwargs) if callable(attr) else attr)
                    pipe.send((res, True))
                elif command == "setattr":
                    name, values = data
                    for env, value in zip(envs, values, strict=True):
                        env.set_wrapper_attr(name, value)
                    pipe.send((None, True))
                elif command == "close":
                    pipe.send((None, True))
                    break
                else:
                    raise ValueError(f"unknown command {command!r}")
            except Exception as exc:  # the parent raises it; this worker stays ready for the next command
                pipe.send(((type(exc), str(exc), traceback.format_exc()), False))
    except (EOFError, BrokenPipeError, ConnectionResetError):  # the parent went away
        pass
    except Exception as exc:  # building the environments failed
        pipe.send(((type(exc), str(exc), traceback.format_exc()), False))
    finally:
        for env in envs:
            env.close()


class BatchedVectorEnv(VectorEnv):
    """`n` environments in `n_workers` processes (default: one per usable CPU), each stepping its group at once.

    Args:
        env_fns: functions that build the environments (cloudpickled, so lambdas work under any start method).
        n_workers: worker processes; the environments are split into contiguous groups as even as possible.
        context: multiprocessing start method ("fork", "forkserver", "spawn"; None: the platform's default).
        autoreset_mode: as Gymnasium's vector envs (default next-step, Gymnasium's default).
        copy: return copies of the observation batch (False: a view of the shared buffer, overwritten next step).
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        *,
        n_workers: int | None = None,
        context: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        copy: bool = True,
    ) -> None:
        self.closed = True  # until the workers are up (close() and __del__ are safe on a half-built instance)
        n_envs = len(env_fns)
        if n_envs < 1:
            raise ValueError(f"BatchedVectorEnv: n_envs = {n_envs} (needs >= 1 environment)")
        workers = min(n_envs, usable_cpus()) if n_workers is None else n_workers
        if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or not 1 <= workers <= n_envs:
            raise ValueError(f"BatchedVectorEnv: n_workers = {n_workers!r} (an integer from 1 to n_envs = {n_envs})")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            accepted = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(f"BatchedVectorEnv: autoreset_mode = {autoreset_mode!r} (one of {accepted})") from None
        self.num_envs = n_envs
        self.n_workers = int(workers)
        self.copy = copy
        self._groups = [range(int(g[0]), int(g[-1]) + 1) for g in np.array_split(np.arange(n_envs), self.n_workers)]

        # The spaces and metadata come from one environment built here (as AsyncVectorEnv does): the shared
        # observation buffer must exist before the workers start.
        probe = env_fns[0]()
        self.single_observation_space = probe.observation_space
        self.single_action_space = probe.action_space
        self.metadata = dict(probe.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        self.render_mode = probe.render_mode
        probe.close()
        del probe
        self.observation_space = batch_space(self.single_observation_space, n_envs)
        self.action_space = batch_space(self.single_action_space, n_envs)

        ctx = mp.get_context(context)
        self._obs_buffer = create_shared_memory(self.single_observation_space, n=n_envs, ctx=ctx)
        self._observations = read_from_shared_memory(self.single_observation_space, self._obs_buffer, n=n_envs)
        self._pipes: list[Any] = []
        self.processes: list[Any] = []
        owner = os.getpid()
        try:
            for w, group in enumerate(self._groups):
                parent_pipe, child_pipe = ctx.Pipe()
                proc = ctx.Process(
                    target=_worker,
                    name=f"auvsim-BatchedVectorEnv-{w}",
                    args=(
                        group.start,
                        CloudpickleWrapper([env_fns[i] for i in group]),
                        child_pipe,
                        parent_pipe,
                        self._obs_buffer,
                        self.single_observation_space,
                        self.autoreset_mode,
                        owner,
                        n_envs,
                    ),
                    daemon=True,
                )
                proc.start()
                child_pipe.close()
                self._pipes.append(parent_pipe)
                self.processes.append(proc)
            self.closed = False
            spaces = self._gather()
        except BaseException:
            self.closed = False
            self.close(terminate=True)
            raise
        for obs_space, act_space in spaces:
            if obs_space != self.single_observation_space or act_space != self.single_action_space:
                self.close()
                raise RuntimeError(
                    "BatchedVectorEnv: the environments' spaces differ "
                    f"({obs_space}, {act_space} vs {self.single_observation_space}, {self.single_action_space})"
                )

    # ------------------------------------------------------------------ plumbing
    def _gather(self) -> list[Any]:
        """One answer from every worker; a worker's error is raised here (after every answer is read)."""
        # Read (and unpickle) each answer as it arrives, so a worker's infos load while another still steps.
        answers: list[Any] = [None] * len(self._pipes)
        index = {id(pipe): w for w, pipe in enumerate(self._pipes)}
        pending = list(self._pipes)
        while pending:
            for pipe in mp_connection.wait(pending):
                w = index[id(pipe)]
                try:
                    answers[w] = pipe.recv()
                except EOFError:
                    self.processes[w].join(5)
                    code = self.processes[w].exitcode
                    self.close(terminate=True)  # the other workers' answers are out of step now
                    raise RuntimeError(f"BatchedVectorEnv: worker {w} exited (exit code {code})") from None
                pending.remove(pipe)
        for w, (payload, ok) in enumerate(answers):
            if not ok:
                exc_type, message, trace = payload
                try:
                    exc = exc_type(message)
                except Exception:
                    exc = RuntimeError(f"{exc_type.__name__}: {message}")
                exc.add_note(f"in BatchedVectorEnv worker {w} (environments {list(self._groups[w])}):\n{trace}")
                raise exc
        return [payload for payload, _ in answers]

    def _check_open(self) -> None:
        if self.closed:
            raise gym.error.ClosedEnvironmentError("BatchedVectorEnv: used after close()")

    def _obs(self) -> Any:
        return deepcopy(self._observations) if self.copy else self._observations

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset every environment (or those in `options["reset_mask"]`); seeds as Gymnasium's vector envs."""
        self._check_open()
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(
                f"If seeds are passed as a list the length must match num_envs={self.num_envs} "
                f"but got length={len(seeds)}."
            )
        options = dict(options) if options is not None else None
        mask = np.ones(self.num_envs, np.bool_)
        if options is not None and "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
                raise ValueError(
                    f"options['reset_mask'] must be a numpy bool array of shape ({self.num_envs},), got {mask!r}"
                )
            if not mask.any():
                raise ValueError("options['reset_mask'] must hold at least one True value")
        for pipe, group in zip(self._pipes, self._groups, strict=True):
            pipe.send(("reset", ([seeds[i] for i in group], options, [bool(mask[i]) for i in group])))
        infos = merge_infos(self._gather())
        return self._obs(), infos

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment once (an ended one is reset instead under next-step autoreset)."""
        self._check_open()
        if isinstance(self.single_action_space, Box):
            batch = np.asarray(actions)  # its rows are the environments' actions: one pickle per worker
            parts = [batch[g.start : g.stop] for g in self._groups]
        else:
            per_env = list(iterate(self.action_space, actions))
            parts = [per_env[g.start : g.stop] for g in self._groups]
        for pipe, part in zip(self._pipes, parts, strict=True):
            pipe.send(("step", part))
        answers = self._gather()
        flags = np.concatenate([f for f, _ in answers], axis=1)
        infos = merge_infos([i for _, i in answers])
        terminations, truncations = flags[1].astype(np.bool_), flags[2].astype(np.bool_)
        return self._obs(), flags[0].copy(), terminations, truncations, infos

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call (or read) `name` on every environment, in environment order."""
        self._check_open()
        if name in ("reset", "step", "close"):
            raise ValueError(f"BatchedVectorEnv.call: use {name}() directly")
        for pipe in self._pipes:
            pipe.send(("call", (name, args, kwargs)))
        return tuple(x for group in self._gather() for x in group)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Read attribute `name` of every environment."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set `name` on every environment: one value for all, or a list / tuple of one per environment."""
        self._check_open()
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"BatchedVectorEnv.set_attr: {len(values)} values for {self.num_envs} environments")
        for pipe, group in zip(self._pipes, self._groups, strict=True):
            pipe.send(("setattr", (name, [values[i] for i in group])))
        self._gather()

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        return self.get_attr("np_random_seed")

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        return self.get_attr("np_random")

    def close_extras(self, timeout_s: float = 10.0, terminate: bool = False) -> None:
        """Stop the workers: ask them to close their environments, then terminate any that do not exit."""
        if not terminate:
            for pipe in self._pipes:
                try:
                    pipe.send(("close", None))
                except (BrokenPipeError, OSError):
                    pass
            for pipe in self._pipes:
                try:
                    if pipe.poll(timeout_s):
                        pipe.recv()
                except (EOFError, OSError):
                    pass
        for proc in self.processes:
            proc.join(0 if terminate else timeout_s)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout_s)
        for pipe in self._pipes:
            pipe.close()

    def __enter__(self) -> BatchedVectorEnv:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "closed", True):
            self.close(terminate=True)

    def __repr__(self) -> str:
        return f"BatchedVectorEnv(num_envs={self.num_envs}, n_workers={self.n_workers})"


def make_vec(
    num_envs: int = 1,
    *,
    n_workers: int | None = None,
    context: str | None = None,
    autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
    copy: bool = True,
    **env_kwargs: Any,
) -> BatchedVectorEnv:
    """`num_envs` CableSearch-v0 environments in a `BatchedVectorEnv` (`gym.make_vec`'s default for the id).

    `env_kwargs` go to every `CableSearchEnv` (e.g. `sets=[...]`, `action_repeat=4`); seeds come from `reset`.
    """
    from auvsim.envs.cable_search import CableSearchEnv

    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
        raise ValueError(f"make_vec: num_envs = {num_envs!r} (an integer >= 1)")
    fns = [functools.partial(CableSearchEnv, **env_kwargs) for _ in range(int(num_envs))]
    return BatchedVectorEnv(fns, n_workers=n_workers, context=context, autoreset_mode=autoreset_mode, copy=copy)
