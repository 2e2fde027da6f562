"""A Stable-Baselines3 ``VecEnv`` over :class:`wiresort.WireSortVectorEnv` (needs
``stable-baselines3``; ``pip install wiresort[sb3]``)::

    from stable_baselines3 import PPO
    from wiresort.sb3 import WireSortSb3VecEnv
    model = PPO("MlpPolicy", WireSortSb3VecEnv(num_envs=8, objects=1), n_steps=256).learn(10_000)

Single environments need no adapter: SB3 takes ``gymnasium.make("wiresort/Sticks-N1-v0")``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from .envs import WireSortVectorEnv


class WireSortSb3VecEnv(VecEnv):
    """SB3's vector-env protocol (``terminal_observation`` and ``TimeLimit.truncated`` in the
    per-env infos) over the native vector env; arguments as :class:`WireSortVectorEnv`."""

    def __init__(self, num_envs: int = 8, task: str = "sticks", objects: int = 1, **kwargs: Any):
        self.venv = WireSortVectorEnv(num_envs, task, objects, **kwargs)
        super().__init__(num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        dones = term | trunc
        out = []
        for i in range(self.num_envs):
            info: dict[str, Any] = {"success": bool(infos["success"][i]),
                                    "TimeLimit.truncated": bool(trunc[i] and not term[i])}
            if dones[i]:
                info["terminal_observation"] = infos["final_obs"][i]
                info["is_success"] = bool(infos["success"][i])
            out.append(info)
        return obs, rew.astype(np.float32), dones, out

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise NotImplementedError(f"the native vector env has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))
