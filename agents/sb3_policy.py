"""``sb3:PATH.zip``: a Stable-Baselines3 model file as a policy, loaded without unpickling.

An SB3 ``.zip`` (``model.save``) holds ``policy.pth`` (the network's state dict,
plain tensors) and ``data``, a JSON document in which every value that JSON cannot
hold (the policy class, the spaces, ``policy_kwargs`` with its activation class,
the schedules) is a base64 cloudpickle blob. ``PPO.load`` unpickles those blobs,
which can run any code the file's author chose. This loader never does:

- ``policy.pth`` is read with ``torch.load(weights_only=True)`` (tensors only);
- of ``data`` it reads only the readable descriptions SB3 writes beside each blob
  (the policy class's name, ``net_arch``, the activation's class name, the spaces'
  type, shape, bounds and size) and ignores the blobs;
- the network is rebuilt from an allow-list of SB3 policy classes and torch
  activations with the *arena's* own spaces, and the weights must fit it exactly.

Accepted: ``MlpPolicy`` files of PPO / A2C (``ActorCriticPolicy``, any optimizer settings), DQN
(``DQNPolicy``) and sb3-contrib's RecurrentPPO (``MlpLstmPolicy``,
``RecurrentActorCriticPolicy``), trained on the arena's discrete action table, and the
actor-critic ones trained on its controller vector (``action_mode="continuous"``, a Box).
A file for other observations (another arena or feature set) or another action
space is refused with a message that names the mismatch. The policy acts
greedily (the most likely action / highest Q; in a Box the Gaussian's mean, clipped to
the controller's bounds as SB3's ``predict`` clips it; a file trained behind
``gymnasium.wrappers.RescaleAction``, whose Box is any finite rescaling of the controller's,
is clipped to its own Box and mapped back onto the controller's as the wrapper mapped it;
another Box, with an infinite bound or a low not below its high, is refused); a recurrent policy keeps its LSTM
state in the policy object and clears it on ``reset``. A model trained behind
``VecNormalize`` plays unnormalised observations here (its statistics are a separate file):
train without it, or fold the normalisation into the env.
"""

from __future__ import annotations

import ast
import io
import json
import pickle
import re
import struct
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np

from agents.specs import SB3_ENTRIES, PolicySpecError
from envs.registry import arena_class

# SB3 policy class name -> (module, algorithm family)
POLICY_CLASSES = {
    "ActorCriticPolicy": ("stable_baselines3.common.policies", "actor-critic"),
    "DQNPolicy": ("stable_baselines3.dqn.policies", "dqn"),
    "RecurrentActorCriticPolicy": ("sb3_contrib.common.recurrent.policies", "recurrent"),
}
# the activations the numpy forward pass knows
ACTIVATIONS = {"ReLU": lambda h: np.maximum(h, 0.0, out=h), "Tanh": lambda h: np.tanh(h, out=h)}
# policy_kwargs keys that only configure training (the optimizer, e.g. A2C's default RMSprop):
# acting never builds an optimizer, so they are skipped whatever their value
TRAINING_ONLY_KWARGS = ("optimizer_class", "optimizer_kwargs")
# policy_kwargs keys rebuilt from their readable (literal) form
LITERAL_KWARGS = (
    "net_arch", "ortho_init", "lstm_hidden_size", "n_lstm_layers", "shared_lstm", "enable_critic_lstm",
    "share_features_extractor", "normalize_images", "log_std_init", "squash_output", "use_expln",
    "full_std", "use_sde",
)


class SB3FileError(PolicySpecError):
    """An ``sb3:`` file that cannot be played here (unreadable, other arena, unsupported)."""


def _literal(text: str, where: str, key: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        raise SB3FileError(f"{where}: cannot read {key} = {text!r} (only literal values are accepted)") from None


def _class_name(entry: dict, where: str) -> str:
    """The SB3 policy class named by the readable part of a serialized ``policy_class``."""
    init = str(entry.get("__init__", ""))
    m = re.match(r"<function (\w+)\.__init__", init)
    if not m:
        raise SB3FileError(f"{where}: policy class not recognised ({init[:60]!r})")
    return m.group(1)


_ZIP_START = b"PK\x03\x04"  # a zip's first local file header
_END, _END64, _LOCATOR64 = b"PK\x05\x06", b"PK\x06\x06", b"PK\x06\x07"  # its end records


def whole_zip(fh, size: int) -> bool:
    """Whether an open file is one whole zip archive: its end record closes the file and its
    central directory ends where that record (or the zip64 one) begins, with nothing before
    the archive. A file cut short fails this even where ``zipfile`` opens it: it finds the end
    record of an archive stored *inside* (``policy.pth`` is a torch zip) and reads that one."""
    tail_len = min(size, 22 + 0xFFFF)  # the end record and the longest comment
    fh.seek(size - tail_len)
    tail = fh.read(tail_len)
    at = tail.rfind(_END)
    if at < 0 or len(tail) - at < 22:
        return False
    *_, cd_size, cd_offset, comment = struct.unpack("<4s4H2LH", tail[at : at + 22])
    end = size - tail_len + at
    if end + 22 + comment != size:
        return False
    if at >= 20 and tail[at - 20 : at - 16] == _LOCATOR64:  # a zip64 archive: its sizes are in the zip64 record
        end = struct.unpack("<Q", tail[at - 12 : at - 4])[0]
        fh.seek(end)
        record = fh.read(56)
        if len(record) < 56 or not record.startswith(_END64):
            return False
        cd_size, cd_offset = struct.unpack("<QQ", record[40:56])
    return cd_offset + cd_size == end


def read_sb3_zip(path: str | Path) -> tuple[dict, dict]:
    """(readable data, policy state dict) of an SB3 model file, refusing what is not one."""
    import torch

    p = Path(path)
    where = f"sb3 file {str(p)!r}"
    if not p.is_file():
        saved = p.with_name(p.name + ".zip") if p.name else None  # model.save("runs/x") writes runs/x.zip
        also = (f" (model.save added .zip: sb3:{saved})"
                if saved is not None and p.suffix.lower() != ".zip" and saved.is_file() else "")
        raise SB3FileError(f"{where}: no such file{also}")
    try:
        with open(p, "rb") as fh:
            size = p.stat().st_size
            head, whole = fh.read(4), whole_zip(fh, size)
    except OSError as exc:
        raise SB3FileError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    truncated = f"{where}: truncated or corrupt ({size} bytes; re-save or re-download it)"
    if not whole:
        if head == _ZIP_START or zipfile.is_zipfile(p):  # begins like an archive, or holds one, but is not one
            raise SB3FileError(f"{truncated}: not a whole zip archive")
        raise SB3FileError(f"{where}: not a zip archive (a Stable-Baselines3 model.save file is one)")
    try:
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
            missing = [n for n in SB3_ENTRIES if n not in names]
            if missing:
                raise SB3FileError(f"{where}: not a Stable-Baselines3 model file (no {', '.join(missing)} inside)")
            blob, weights = z.read("data"), z.read("policy.pth")  # (each checked against its CRC)
    # a bad CRC, a cut deflate stream, a member header that is not one
    except (zipfile.BadZipFile, EOFError, OSError, zlib.error, NotImplementedError) as exc:
        first = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
        raise SB3FileError(f"{truncated}: {first}") from None
    try:
        data = json.loads(blob)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SB3FileError(f"{where}: its 'data' entry is not JSON ({exc})") from None
    try:
        # weights_only: tensors and plain containers, nothing that can run code
        with warnings.catch_warnings():  # torch's notes on pickle protocols are not the user's business
            warnings.simplefilter("ignore")
            state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable weights file is the same refusal
        # not torch's own text: it advises loading with weights_only=False, the very load
        # (one that can run code) this loader exists to refuse
        if isinstance(exc, pickle.UnpicklingError):
            reason = "it holds objects other than tensors, which could run code when loaded: refused"
        else:
            reason = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ''}"
        raise SB3FileError(f"{where}: cannot read policy.pth as plain tensors ({reason})") from None
    if not isinstance(data, dict) or not isinstance(state, dict):
        raise SB3FileError(f"{where}: unexpected layout of data / policy.pth")
    return data, state


def check_spaces(data: dict, arena: str, where: str) -> str:
    """Refuse a file whose observation or action space is not the arena's; return its
    action mode, ``"discrete"`` (the action table) or ``"continuous"`` (the controller)."""
    cls = arena_class(arena)
    obs, act = data.get("observation_space") or {}, data.get("action_space") or {}
    for name, space in (("observation_space", obs), ("action_space", act)):
        if not isinstance(space, dict):  # SB3 writes each space as an object of readable fields
            raise SB3FileError(f"{where}: {name} is {str(space)[:40]!r}, not a space SB3 wrote")
    n_feat, n_act = len(cls.features), len(cls.actions)
    if "Box" not in str(obs.get(":type:", "")):
        raise SB3FileError(f"{where}: observation space {obs.get(':type:')!r} is not a Box of {arena}'s {n_feat} features")
    shape = tuple(_literal(str(obs.get("_shape", "None")), where, "observation_space shape") or ())
    if shape != (n_feat,):
        raise SB3FileError(
            f"{where}: observation shape {shape} does not match {arena}'s {n_feat} features "
            f"(trained on another arena or feature set?)"
        )
    for bound, want in (("low", cls.features.low), ("high", cls.features.high)):
        if not _bounds_match(obs, bound, want):
            raise SB3FileError(f"{where}: observation {bound} bounds differ from {arena}'s features (another feature set?)")
    kind = str(act.get(":type:", "")).rsplit(".", 1)[-1].strip("'>")
    if kind == "Box":
        action_rescaling(act, cls, arena, where)  # (refuses a Box that is not the controller's nor a rescaling)
        return "continuous"
    if kind != "Discrete":
        raise SB3FileError(
            f"{where}: action space {kind or act.get(':type:')!r} is neither Discrete ({arena}'s {n_act}-row action "
            f"table) nor a Box of its {len(cls.controller.low)} controls, so it cannot play {arena}"
        )
    n = _literal(str(act.get("n", "None")), where, "action_space n")
    start = _literal(str(act.get("start", "0")), where, "action_space start")
    if n != n_act or start != 0:
        raise SB3FileError(f"{where}: action space Discrete({n}) does not match {arena}'s {n_act}-row action table")
    return "discrete"


def action_rescaling(act: dict, cls, arena: str, where: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The bounds of a file's action Box where they are not the controller's but a rescaling of
    it (every bound finite, low below high: ``gymnasium.wrappers.RescaleAction``, which SB3's
    ``check_env`` invites for the controller's asymmetric Box, makes one); None where they are
    the controller's. Refuse any other Box, naming both."""
    ctl = cls.controller
    shape = tuple(_literal(str(act.get("_shape", "None")), where, "action_space shape") or ())
    if shape != ctl.low.shape:
        raise SB3FileError(f"{where}: action Box of shape {shape} does not match {arena}'s {len(ctl.low)} controls "
                           f"(trained on another arena?)")
    low, high = _bounds(act, "low"), _bounds(act, "high")
    if low is not None and high is not None and low.shape == high.shape == ctl.low.shape:
        if np.allclose(low, ctl.low) and np.allclose(high, ctl.high):
            return None
        if np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high):
            return low, high
        why = "a bound is infinite" if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))) else \
            "a low bound is not below its high one"
        got = f"low {_show(low)} high {_show(high)}"
    else:
        why = "its bounds are unreadable"
        got = f"low {str(act.get('low'))[:40]!r} high {str(act.get('high'))[:40]!r}"
    raise SB3FileError(
        f"{where}: action Box {got} is neither {arena}'s controller (low {_show(ctl.low)} high {_show(ctl.high)}) "
        f"nor a rescaling of it ({why}); train on the env's own action Box, with no action wrapper"
    )


def _show(bounds: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:g}" for v in bounds.tolist()) + "]"


def _bounds(space: dict, bound: str) -> np.ndarray | None:
    """A Box's readable ``low`` / ``high`` (numpy's print, "[-1. -1. ...]"), None if unreadable."""
    try:
        return np.array(str(space.get(bound, "")).strip("[]").split(), np.float64)
    except ValueError:
        return None


def _bounds_match(space: dict, bound: str, want: np.ndarray) -> bool:
    """Whether a Box's readable ``low`` / ``high`` equals ``want``."""
    got = _bounds(space, bound)
    return got is not None and got.shape == want.shape and bool(np.allclose(got, want))


def _policy_kwargs(data: dict, where: str) -> dict:
    import torch

    raw = data.get("policy_kwargs") or {}
    if not isinstance(raw, dict):
        raise SB3FileError(f"{where}: unreadable policy_kwargs")
    serialized = ":serialized:" in raw
    kwargs = {}
    for key, value in raw.items():
        if key.startswith(":") or key in TRAINING_ONLY_KWARGS:
            continue
        if key == "activation_fn":
            name = str(value).rsplit(".", 1)[-1].rstrip("'>")
            if name not in ACTIVATIONS:
                raise SB3FileError(f"{where}: activation {value!r} not supported (known: {', '.join(ACTIVATIONS)})")
            kwargs[key] = getattr(torch.nn, name)
        elif key in LITERAL_KWARGS:
            kwargs[key] = _literal(str(value), where, key) if serialized else value
            if key in ("squash_output", "use_sde") and kwargs[key]:
                raise SB3FileError(f"{where}: policy_kwargs {key}=True (gSDE) is not supported by the safe loader; "
                                   f"train without it to play the file here")
        else:
            raise SB3FileError(f"{where}: policy_kwargs {key!r} is not supported by the safe loader")
    return kwargs


def _sigmoid(v: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-v))


def _linear_stack(modules, where: str) -> list[tuple[np.ndarray, np.ndarray, str | None]]:
    """(weight[in, out], bias, activation after it) of a run of Linear / activation modules."""
    import torch

    layers: list = []
    for m in modules:
        if isinstance(m, torch.nn.Linear):
            layers.append([m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy(), None])
        elif type(m).__name__ in ACTIVATIONS and layers:
            layers[-1][2] = type(m).__name__
        elif not isinstance(m, (torch.nn.Flatten, torch.nn.Identity)):
            raise SB3FileError(f"{where}: layer {type(m).__name__} not supported")
    return [tuple(layer) for layer in layers]


class NumpyActor:
    """The actor of a live SB3 policy, copied into numpy: logits of one observation.

    A batch-1 torch call costs ~50-70 us, this pass a fraction of that. A recurrent
    actor (``lstm_actor`` then the policy MLP) keeps its LSTM (h, c) here, zeroed
    by ``reset`` as SB3 zeroes it at an episode start. ``family`` is one of
    ``POLICY_CLASSES``' second fields.
    """

    def __init__(self, policy, family: str, where: str = "policy"):
        self.family = family
        self.lstm: list[tuple[np.ndarray, np.ndarray]] = []  # ([W_ih, W_hh]^T stacked, b) per layer
        self.hidden_size = 0
        if family == "dqn":
            self.layers = _linear_stack(policy.q_net.q_net, where)
        else:
            self.layers = _linear_stack([*policy.mlp_extractor.policy_net, policy.action_net], where)
        if family == "recurrent":
            lstm = policy.lstm_actor
            for k in range(lstm.num_layers):
                w_ih = getattr(lstm, f"weight_ih_l{k}").detach().numpy().T
                w_hh = getattr(lstm, f"weight_hh_l{k}").detach().numpy().T
                b = (getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")).detach().numpy().copy()
                # one matmul on [x, h]; torch's gate order: input, forget, cell, output
                self.lstm.append((np.ascontiguousarray(np.vstack([w_ih, w_hh])), b))
            self.hidden_size = lstm.hidden_size
        self.reset()

    def fork(self) -> NumpyActor:
        """Same weights, own LSTM state (one per env that plays it)."""
        twin = object.__new__(NumpyActor)
        twin.family, twin.lstm, twin.layers, twin.hidden_size = self.family, self.lstm, self.layers, self.hidden_size
        twin.reset()
        return twin

    def reset(self) -> None:
        self.h = [np.zeros(self.hidden_size, np.float32) for _ in self.lstm]
        self.c = [np.zeros(self.hidden_size, np.float32) for _ in self.lstm]

    def logits(self, observation: np.ndarray) -> np.ndarray:
        x = np.asarray(observation, np.float32)
        n = self.hidden_size
        for k, (w, b) in enumerate(self.lstm):
            g = np.concatenate([x, self.h[k]]) @ w + b
            sig = _sigmoid(g)  # the cell gate's sigmoid is computed too but unused: one call is cheaper
            self.c[k] = sig[n : 2 * n] * self.c[k] + sig[:n] * np.tanh(g[2 * n : 3 * n])
            self.h[k] = sig[3 * n :] * np.tanh(self.c[k])
            x = self.h[k]
        for w, b, act in self.layers:
            x = x @ w + b
            if act:
                x = ACTIVATIONS[act](x)
        return x


class SB3Policy:
    """An SB3 model file rebuilt without unpickling, acting greedily (``NumpyActor`` inside)."""

    def __init__(self, path: str | Path, arena: str, spec: str | None = None):
        import importlib

        from gymnasium import spaces

        where = f"sb3 file {str(path)!r}"
        data, state = read_sb3_zip(path)
        self.action_mode = check_spaces(data, arena, where)
        if str(data.get("use_sde", False)).lower() == "true":  # SB3 writes it beside the policy, not in its kwargs
            raise SB3FileError(f"{where}: trained with gSDE (use_sde=True), which the safe loader does not rebuild; "
                               f"train with use_sde=False to play it here")
        name = _class_name(data.get("policy_class") or {}, where)
        if name not in POLICY_CLASSES:
            raise SB3FileError(f"{where}: policy class {name} not supported (known: {', '.join(POLICY_CLASSES)})")
        module, self.family = POLICY_CLASSES[name]
        if self.action_mode == "continuous" and self.family == "dqn":
            raise SB3FileError(f"{where}: a DQN file with a Box action space is not an SB3 model")
        policy_cls = getattr(importlib.import_module(module), name)
        cls = arena_class(arena)
        obs_space = spaces.Box(cls.features.low, cls.features.high, dtype=np.float32)
        if self.action_mode == "continuous":
            act_space = spaces.Box(cls.controller.low, cls.controller.high, dtype=np.float32)
        else:
            act_space = spaces.Discrete(len(cls.actions))
        kwargs = _policy_kwargs(data, where)
        try:
            policy = policy_cls(obs_space, act_space, lambda _: 0.0, **kwargs)
            policy.load_state_dict(state, strict=True)
        except (RuntimeError, TypeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0]
            raise SB3FileError(f"{where}: the weights do not fit a {name} with {kwargs or 'default settings'} ({first})") from None
        self.actor = NumpyActor(policy, self.family, where)
        self.spec = spec or f"sb3:{path}"
        self.table = cls.actions.table
        self.low, self.high = cls.controller.low, cls.controller.high
        # a file trained behind RescaleAction: its Box's bounds (None: the controller's own), and the
        # map of that Box onto the controller's, as the wrapper mapped each action it was given
        self.rescaled = None
        if self.action_mode == "continuous":
            self.rescaled = action_rescaling(data["action_space"], cls, arena, where)
        if self.rescaled is not None:
            box_low, box_high = self.rescaled
            self._scale = (self.high.astype(np.float64) - self.low) / (box_high - box_low)

    def reset(self, seed: int | None = None) -> None:
        self.actor.reset()

    def index(self, observation: np.ndarray) -> int:
        """The action table row it picks (a file trained on the table)."""
        if self.action_mode != "discrete":
            raise TypeError(f"{self.spec}: trained on the controller vector, it picks no table row; use act()")
        return int(np.argmax(self.actor.logits(observation)))

    def act(self, observation: np.ndarray) -> np.ndarray:
        if self.action_mode == "continuous":  # the Gaussian's mean is the action_net's output
            if self.rescaled is None:
                return np.clip(self.actor.logits(observation), self.low, self.high).astype(np.float32)
            box_low, box_high = self.rescaled  # clipped to the file's Box as SB3 clips it, then mapped
            mean = np.clip(self.actor.logits(observation).astype(np.float64), box_low, box_high)
            return np.clip(self.low + (mean - box_low) * self._scale, self.low, self.high).astype(np.float32)
        return self.table[self.index(observation)]


def sb3_policy_from_spec(arena: str, arg: str | None, spec: str) -> SB3Policy:
    """``SPEC_KINDS`` factory for ``sb3:PATH.zip``."""
    if not arg:
        raise SB3FileError(f"{spec!r}: give a Stable-Baselines3 model file, e.g. sb3:runs/sumo_lstm.zip")
    return SB3Policy(arg, arena, spec=spec)
