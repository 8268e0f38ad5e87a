"""Safe checkpoints: one ``.safetensors`` file, weights plus JSON metadata, never pickle.

Format
    A standard safetensors file (8-byte little-endian header length, JSON header,
    raw little-endian tensor bytes). The header's ``__metadata__`` holds one key,
    ``"playground"``, whose value is a JSON document::

        {
          "format": 1,
          "arena": "tank", "arena_version": 1,
          "features": ["self_x", ...],             # observation feature names, in order
          "actions": ["up", ...],                  # the discrete action table, in order
          "action_table": {"source": "extracted", "controls": [...], "names": [...], "rows": [[...]]},
                                                   # optional: rows of their own (agents.demo_actions)
          "algorithm": "dueling-dqn",
          "network": {"type": "q_mlp", "hidden": [256, 256], "dueling": true},
          "training": {"steps": 123456, "seconds": 840.0, "args": {...}},
          "evaluation": {"heuristic:5": {"games": 40, "win_rate": 0.6, ...}, ...},
          "created": "2026-12-13T05:00:00+00:00",
          "name": "Tank DQN"                       # friendly name for menus (optional)
        }

Imitation nets may add ``network.history`` (the last n actions as one-hot inputs) and
``network.type == "split_mlp"`` (motion and discrete heads); see ``QPolicy``.

Building a policy (``QPolicy``) checks the network description strictly: whole numbers
that are not booleans, every layer's weight and bias shape against the one before it, and
no stored tensor the description does not use; anything else that fails is still a
``CheckpointError`` naming the file.

Loading (``load_checkpoint``) parses the header itself before touching any tensor,
so every bad file is refused with a message that says what is wrong: missing or
unreadable, a pickle / ``torch.save`` file (refused, never unpickled), truncated,
missing metadata, another arena, other observation features, another action table (or a
stored one over other controls or outside their ranges).
Nothing in this module can execute code from a file.

A loaded checkpoint becomes a greedy :class:`Policy` (``QPolicy``): argmax Q picks a
row of the arena's action table. The tiny MLP runs in numpy (faster than torch at
batch 1, see ``tests/agents/bench_inference.py``).
"""

from __future__ import annotations

import json
import math
import os
import struct
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from agents.specs import SB3_ENTRIES, SHIPPED_BOTS, PolicySpecError, sb3_hint
from envs.registry import arena_class

SUFFIX = ".safetensors"

CLOCK_ONLY_STEPS = 10**12
"""the step budget of a run given only a clock (``playground train ARENA ALGO --minutes M``): no run
reaches it, so the clock stops the run; its metadata records ``total_steps`` as null, not this"""


def recorded_args(args: dict[str, Any]) -> dict[str, Any]:
    """A trainer's arguments as its checkpoint's ``training.args`` records them."""
    return {**args, "total_steps": None} if args.get("total_steps") == CLOCK_ONLY_STEPS else args
SAMPLED_ALGORITHMS = ("bc", "dagger", "distilled")  # bare paths to these act by sampling their softmax
MAX_HISTORY = 29  # network.history: the last n actions as input; trainers accept the same 0..29
FORMAT_VERSION = 1
METADATA_KEY = "playground"
MAX_HEADER_BYTES = 100 * 1024 * 1024  # the safetensors limit
_DTYPES = {"F32": (np.float32, 4), "F64": (np.float64, 8), "F16": (np.float16, 2), "I64": (np.int64, 8), "I32": (np.int32, 4)}
# leading bytes of formats we refuse: pickle protocols 2..5 and zip (torch.save)
_PICKLE_MAGIC = (b"\x80\x02", b"\x80\x03", b"\x80\x04", b"\x80\x05")
_ZIP_MAGIC = b"PK\x03\x04"


class CheckpointError(PolicySpecError):
    """A checkpoint that cannot be used: the message says which check failed."""


class OtherArenaError(CheckpointError):
    """A sound checkpoint of another arena: nothing is wrong with it, it only plays ``trained_on``."""

    def __init__(self, message: str, trained_on: str):
        super().__init__(message)
        self.trained_on = trained_on


@dataclass
class Checkpoint:
    path: Path
    metadata: dict[str, Any]
    tensors: dict[str, np.ndarray]

    @property
    def arena(self) -> str:
        return self.metadata["arena"]

    @property
    def name(self) -> str:
        return self.metadata.get("name") or self.path.stem


# ---------------------------------------------------------------------- writing
def checkpoint_metadata(
    arena: str,
    algorithm: str,
    network: dict[str, Any],
    training: dict[str, Any] | None = None,
    evaluation: dict[str, Any] | None = None,
    name: str | None = None,
    action_table: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The metadata document for a checkpoint trained on ``arena``; with ``action_table``
    (``agents.demo_actions.table_doc``) the checkpoint acts over those rows instead of the
    arena's fixed table."""
    cls = arena_class(arena)
    return {
        "format": FORMAT_VERSION,
        "arena": cls.name,
        "arena_version": cls.version,
        "features": list(cls.features.names),
        "actions": list(action_table["names"]) if action_table else list(cls.actions.names),
        **({"action_table": action_table} if action_table else {}),
        "algorithm": algorithm,
        "network": network,
        "training": training or {},
        "evaluation": evaluation or {},
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        **({"name": name} if name else {}),
    }


def save_checkpoint(path: str | os.PathLike, tensors: dict[str, np.ndarray], metadata: dict[str, Any]) -> Path:
    """Write weights and metadata to one safetensors file, atomically (temp file + rename)."""
    from safetensors.numpy import save_file

    path = Path(path)
    if path.suffix != SUFFIX:
        raise CheckpointError(f"checkpoint path must end in {SUFFIX}, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in tensors.items()}
    tmp = path.with_name(path.name + ".tmp")
    save_file(arrays, str(tmp), metadata={METADATA_KEY: json.dumps(metadata, sort_keys=True)})
    os.chmod(tmp, 0o644)  # safetensors writes 0600; checkpoints are meant to be shared and shipped
    os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------- reading
def update_metadata(path: str | os.PathLike, changes: dict[str, Any]) -> Path:
    """Rewrite a checkpoint with these top-level metadata fields replaced and its weights as
    they were, atomically (an imitation net is measured after it is written)."""
    from safetensors.numpy import load_file

    meta = read_metadata(path)
    return save_checkpoint(path, load_file(str(path)), {**meta, **changes})


def read_header(path: str | os.PathLike) -> tuple[dict[str, Any], int, int]:
    """Parse and sanity-check a safetensors header without loading tensors.

    Returns (header, data_start, file_size). Raises CheckpointError naming the problem.
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} is not a file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
            size = os.fstat(fh.fileno()).st_size
            # a safetensors header length can begin with pickle's bytes too (640 is b"\x80\x02"):
            # a length that fits the file followed by the JSON header's "{" is safetensors
            claimed = struct.unpack("<Q", head)[0] if len(head) == 8 else None
            safetensors_like = claimed is not None and 8 + claimed <= size and fh.read(1) == b"{"
            fh.seek(8)
            if not safetensors_like and (head.startswith(_PICKLE_MAGIC) or head.startswith(_ZIP_MAGIC)):
                is_zip = head.startswith(_ZIP_MAGIC)
                kind = "a zip / torch.save archive" if is_zip else "a Python pickle"
                also = f"; {sb3_hint(str(path))}" if is_zip and _holds_sb3_model(path) else ""  # SB3's model.save writes a zip too
                raise CheckpointError(
                    f"checkpoint {str(path)!r} is {kind}, which can run arbitrary code when loaded; "
                    f"refused (checkpoints must be {SUFFIX} files{also})"
                )
            # JSON (a Markov ensemble, most likely): its first 8 bytes read as a length far past any header
            if not safetensors_like and head.lstrip().startswith(b"{") and (claimed or 0) > MAX_HEADER_BYTES:
                fh.seek(0)
                start = fh.read(4096)
                if b'"markov_ensemble"' in start:
                    raise CheckpointError(f"{str(path)!r} is a Markov ensemble (JSON), not a network checkpoint: "
                                          f"play it as markov:{path}")
                raise CheckpointError(f"checkpoint {str(path)!r} is a JSON file, not a {SUFFIX} checkpoint")
            if len(head) < 8:
                raise CheckpointError(f"checkpoint {str(path)!r} is truncated or not a safetensors file ({size} bytes)")
            (n,) = struct.unpack("<Q", head)
            if n > MAX_HEADER_BYTES or 8 + n > size:
                raise CheckpointError(
                    f"checkpoint {str(path)!r} is truncated or not a safetensors file "
                    f"(header claims {n} bytes, file has {size})"
                )
            raw = fh.read(n)
    except PermissionError:
        raise CheckpointError(f"checkpoint {str(path)!r} is not readable (permission denied)") from None
    except IsADirectoryError:
        raise CheckpointError(f"checkpoint {str(path)!r} is not a file") from None
    try:
        header = json.loads(raw.decode("utf-8"))
        if not isinstance(header, dict):
            raise ValueError("header is not a JSON object")
    except (UnicodeDecodeError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {str(path)!r} is not a safetensors file (bad header: {exc})") from None
    data_start = 8 + n
    data_len = size - data_start
    for key, info in header.items():
        if key == "__metadata__":
            continue
        try:
            begin, end = (int(x) for x in info["data_offsets"])
            dtype = info["dtype"]
            shape = [int(d) for d in info["shape"]]
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"checkpoint {str(path)!r}: malformed entry for tensor {key!r}") from None
        if end > data_len:
            raise CheckpointError(
                f"checkpoint {str(path)!r} is truncated: tensor {key!r} needs bytes up to {end}, "
                f"only {data_len} present"
            )
        if dtype not in _DTYPES or _DTYPES[dtype][1] * math.prod(shape) != end - begin:
            raise CheckpointError(f"checkpoint {str(path)!r}: tensor {key!r} has unsupported dtype or size")
    return header, data_start, size


def _holds_sb3_model(path: str | os.PathLike) -> bool:
    """Whether a zip has a Stable-Baselines3 model's entries (a plain torch.save archive has not)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return set(SB3_ENTRIES) <= set(z.namelist())
    except (OSError, zipfile.BadZipFile):
        return False


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The checkpoint's metadata document (validated only as far as parsing goes)."""
    header, _, _ = read_header(path)
    block = header.get("__metadata__") or {}
    if not isinstance(block, dict):  # safetensors keeps string -> string metadata
        raise CheckpointError(f"checkpoint {str(path)!r}: its __metadata__ is not a table of strings")
    raw = block.get(METADATA_KEY)
    if raw is None:
        raise CheckpointError(f"checkpoint {str(path)!r} has no {METADATA_KEY!r} metadata (not an Arena Playground checkpoint)")
    if not isinstance(raw, str):
        raise CheckpointError(f"checkpoint {str(path)!r}: its {METADATA_KEY!r} metadata is not a JSON string")
    try:
        meta = json.loads(raw)
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except ValueError as exc:
        raise CheckpointError(f"checkpoint {str(path)!r}: metadata is not valid JSON ({exc})") from None
    missing = [k for k in ("format", "arena", "features", "actions", "algorithm", "network") if k not in meta]
    if missing:
        raise CheckpointError(f"checkpoint {str(path)!r}: metadata lacks {', '.join(missing)}")
    if meta["format"] != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint {str(path)!r}: metadata format {meta['format']!r}, expected {FORMAT_VERSION}")
    for key, kind, what in (("arena", str, "an arena name"), ("features", list, "a list of feature names"),
                            ("actions", list, "a list of action names"), ("algorithm", str, "a name"),
                            ("network", dict, "an object")):
        value = meta[key]
        if not isinstance(value, kind) or (kind is list and not all(isinstance(v, str) for v in value)):
            raise CheckpointError(f"checkpoint {str(path)!r}: metadata {key!r} must be {what}, got {str(value)[:60]!r}")
    activation = meta["network"].get("activation", "relu")  # (what every net here is; older files do not say)
    if activation != "relu":
        raise CheckpointError(f"checkpoint {str(path)!r}: its network's activation is {str(activation)[:40]!r}; "
                              "the playground plays ReLU nets (an SB3 model plays as sb3:PATH.zip)")
    return meta


def validate_against_arena(meta: dict[str, Any], arena: str, where: str = "checkpoint") -> None:
    """Raise CheckpointError unless the metadata fits the arena's current features and actions.

    Actions: the arena's fixed table, or a stored ``action_table`` (the demonstrations' own
    combinations, ``agents.demo_actions``) over the arena's controls."""
    from envs.registry import ARENAS

    cls = arena_class(arena)
    if meta["arena"] != cls.name and meta["arena"] not in ARENAS:
        raise CheckpointError(f"{where} was trained on an arena this playground does not have ({meta['arena']!r}; "
                              f"it has {', '.join(ARENAS)})")
    if meta["arena"] != cls.name:
        # a variant is refused too, even one with the same features and actions (soccer-sudden-death):
        # its games differ (overtime a soccer bot never saw), and a bot's tallies stay in the arena it learnt
        trained = arena_class(meta["arena"])
        kin = (f" ({cls.name} and {trained.name} are both {cls.family} arenas, with other rules; a bot plays the "
               f"arena it was trained on)" if trained.family == cls.family else "")
        raise OtherArenaError(f"{where} was trained on {meta['arena']}, not {cls.name}: "
                              f"play it in the {meta['arena']} arena{kin}", meta["arena"])
    if meta.get("arena_version") != cls.version:
        warnings.warn(
            f"{where} was trained on {cls.name} version {meta.get('arena_version')}, this is version {cls.version}",
            stacklevel=3,
        )
    want, got = list(cls.features.names), list(meta["features"])
    if got != want:
        missing = [n for n in want if n not in got]
        extra = [n for n in got if n not in want]
        parts = []
        if missing:
            parts.append(f"missing {missing}")
        if extra:
            parts.append(f"unknown {extra}")
        if not parts:
            first = next(i for i, (a, b) in enumerate(zip(want, got)) if a != b)
            parts.append(f"order differs from position {first} ({got[first]!r} where the arena has {want[first]!r})")
        raise CheckpointError(f"{where}: observation features differ from {cls.name}'s: " + "; ".join(parts))
    if meta.get("action_table") is not None:  # the demonstrations' own table (agents.demo_actions)
        from agents.demo_actions import ActionTableError, table_from_doc

        try:
            table = table_from_doc(cls.name, meta["action_table"], where)
        except ActionTableError as exc:
            raise CheckpointError(str(exc)) from None
        if list(table.names) != list(meta["actions"]):
            raise CheckpointError(f"{where}: its action names differ from its stored action table")
        return
    # an older arena version explains a changed table, and says what to do about it
    older = (f" ({cls.name} version {meta.get('arena_version')}'s table; this is version {cls.version}: "
             f"retrain it with this version)") if meta.get("arena_version") != cls.version else ""
    if len(meta["actions"]) != len(cls.actions):
        raise CheckpointError(
            f"{where}: action count differs: checkpoint has {len(meta['actions'])} actions, "
            f"{cls.name} has {len(cls.actions)}{older}"
        )
    if list(meta["actions"]) != list(cls.actions.names):
        raise CheckpointError(f"{where}: action table differs{older}: {meta['actions']} vs {list(cls.actions.names)}")


def load_checkpoint(path: str | os.PathLike, arena: str | None = None) -> Checkpoint:
    """Read and validate a checkpoint; with ``arena``, check that it fits that arena."""
    from safetensors.numpy import load_file

    path = Path(path)
    meta = read_metadata(path)
    where = f"checkpoint {str(path)!r}"
    if arena is not None:
        validate_against_arena(meta, arena, where)
    try:
        tensors = load_file(str(path))
    except Exception as exc:  # safetensors raises its own error types
        raise CheckpointError(f"{where} is truncated or not a safetensors file ({exc})") from None
    for name, t in tensors.items():  # bytes damaged inside a tensor pass every check above
        if np.issubdtype(t.dtype, np.floating) and not np.isfinite(t).all():
            bad = int(t.size - np.isfinite(t).sum())
            raise CheckpointError(f"{where}: tensor {name!r} holds {bad} non-finite value{'s' * (bad != 1)} (NaN or "
                                  f"inf), so its bot cannot play: the file is damaged or its training diverged; "
                                  f"retrain it or copy it again")
    return Checkpoint(path, meta, tensors)


# ---------------------------------------------------------------------- acting
class QPolicy:
    """Greedy policy of a Q-network MLP: argmax Q picks a row of the action table.

    Tensor names follow ``agents.dqn.QNetwork``: ``hidden.{i}.weight/bias`` (ReLU),
    then ``q.weight/bias`` or, for a dueling head, ``value.*`` and ``advantage.*``.
    With ``network.inputs == "obs+delta"`` the net reads ``[obs, obs - previous obs]``
    (zero change on the first decision after ``reset``): call ``act`` once per decision.

    Imitation nets (``agents.bc``) add: a stored ``action_table`` (the rows are the
    demonstrations' own combinations, ``agents.demo_actions``); ``network.history = n``
    (the input also holds the one-hot rows of the last ``n`` actions taken, newest first,
    remembered here and cleared by ``reset``); and ``network.type == "split_mlp"``: a
    motion net (``motion.hidden.{i}`` then ``motion.out``) scores the table's distinct axis
    combinations, a discrete net (``discrete.*``) its distinct button combinations, and a
    row's logit is the sum of the two log-softmaxes (``network.motion_of_row`` /
    ``network.buttons_of_row`` map rows to combinations).
    """

    NETWORK_TYPES = ("q_mlp", "split_mlp")

    def __init__(self, ckpt: Checkpoint, spec: str | None = None):
        where = f"checkpoint {str(ckpt.path)!r}"
        try:
            self._load(ckpt, spec, where)
        except CheckpointError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            # a description the checks below did not foresee: still one clear line, never a traceback
            raise CheckpointError(f"{where}: its network cannot be built ({type(exc).__name__}: {exc})") from None

    def _load(self, ckpt: Checkpoint, spec: str | None, where: str) -> None:
        from agents.demo_actions import ActionTableError, table_of

        net = ckpt.metadata["network"]
        if not isinstance(net, dict):
            raise CheckpointError(f"{where}: metadata field 'network' must be an object, got {net!r}")
        if net.get("type") not in self.NETWORK_TYPES:
            raise CheckpointError(f"{where}: network type {net.get('type')!r} cannot act as a Q policy")
        self.spec = spec or f"dqn:{ckpt.path}"
        self.name = ckpt.name
        self.metadata = ckpt.metadata
        try:
            self.table = table_of(ckpt.arena, ckpt.metadata, where).table
        except ActionTableError as exc:
            raise CheckpointError(str(exc)) from None
        if "temperature" in net and not _is_positive_number(net["temperature"]):
            raise CheckpointError(f"{where}: network.temperature must be a positive number, got {net['temperature']!r}")
        inputs = net.get("inputs", "obs")
        if inputs not in ("obs", "obs+delta"):
            raise CheckpointError(f"{where}: unknown network inputs {inputs!r}")
        self.deltas = inputs == "obs+delta"
        self.prev: np.ndarray | None = None
        self.history_len = _int_field(net, "history", where, 0, MAX_HISTORY, default=0)
        self.recent = [-1] * self.history_len
        n_in = len(ckpt.metadata["features"]) * (2 if self.deltas else 1) + self.history_len * len(self.table)
        t = ckpt.tensors
        self.split = net["type"] == "split_mlp"
        used: list[str] = []
        if self.split:
            self.layers = []
            self.motion = _mlp_chain(t, "motion.", _widths(net, "motion_hidden", where), n_in, None, where, used)
            self.discrete = _mlp_chain(t, "discrete.", _widths(net, "discrete_hidden", where), n_in, None, where, used)
            self.motion_of_row = _row_map(net, "motion_of_row", len(self.table), self.motion[-1][0].shape[1], where)
            self.buttons_of_row = _row_map(net, "buttons_of_row", len(self.table), self.discrete[-1][0].shape[1], where)
        else:
            hidden = _widths(net, "hidden", where)
            self.dueling = net.get("dueling", False)
            if not isinstance(self.dueling, bool):
                raise CheckpointError(f"{where}: network.dueling must be true or false, got {self.dueling!r}")
            body = _mlp_chain(t, "", hidden, n_in, None, where, used, out=None)
            self.layers = body
            prev = body[-1][0].shape[1] if body else n_in
            if self.dueling:
                # fold the dueling merge Q = V + A - mean(A) into one linear layer
                (wa, ba), = _mlp_chain(t, "advantage", (), prev, len(self.table), where, used, out="")
                (wv, bv), = _mlp_chain(t, "value", (), prev, 1, where, used, out="")
                w = wa - wa.mean(axis=1, keepdims=True) + wv
                b = ba - ba.mean() + bv
                self.out = (np.ascontiguousarray(w), b.copy())
            else:
                self.out, = _mlp_chain(t, "q", (), prev, len(self.table), where, used, out="")
            if net.get("control_heads") is not None:  # ControlPolicy's continuous heads (agents.bc)
                if net["control_heads"] != ["axes", "buttons"]:
                    raise CheckpointError(f"{where}: network.control_heads must be ['axes', 'buttons'], "
                                          f"got {net['control_heads']!r}")
                c = arena_class(ckpt.arena).controller
                for head, n in (("axes", len(c.axes)), ("buttons", len(c.buttons))):
                    _mlp_chain(t, head, (), prev, n, where, used, out="")
        unused = sorted(set(t) - set(used))
        if unused:
            raise CheckpointError(f"{where}: tensors {unused} are not part of its network {net['type']!r} "
                                  f"(metadata and weights disagree)")

    def reset(self, seed: int | None = None) -> None:
        self.prev = None  # the greedy policy is deterministic; only the delta / action memory is per game
        self.recent = [-1] * self.history_len

    def _inputs(self, observation: np.ndarray) -> np.ndarray:
        h = np.asarray(observation, np.float32)
        if self.deltas:
            prev = h if self.prev is None else self.prev
            self.prev = h.copy()
            h = np.concatenate([h, h - prev])
        if self.history_len:
            k = len(self.table)
            onehot = np.zeros(self.history_len * k, np.float32)
            for slot, a in enumerate(self.recent):
                if a >= 0:
                    onehot[slot * k + a] = 1.0
            h = np.concatenate([h, onehot])
        return h

    def q_values(self, observation: np.ndarray) -> np.ndarray:
        """Scores of the table's rows (logits for imitation nets). Reads the delta memory,
        never the action memory's update: ``act`` records the row it chose (``remember``)."""
        h = self._inputs(observation)
        if self.split:
            m = _log_softmax(_mlp_forward(h, self.motion))
            d = _log_softmax(_mlp_forward(h, self.discrete))
            return m[self.motion_of_row] + d[self.buttons_of_row]
        for w, b in self.layers:
            h = h @ w
            h += b
            np.maximum(h, 0.0, out=h)
        return h @ self.out[0] + self.out[1]

    def remember(self, row: int) -> None:
        """Push the row just taken into the action history (no-op without history inputs)."""
        if self.history_len:
            self.recent.insert(0, int(row))
            self.recent.pop()

    def act(self, observation: np.ndarray) -> np.ndarray:
        i = int(np.argmax(self.q_values(observation)))
        self.remember(i)
        return self.table[i]

    def observe_executed(self, observation: np.ndarray, controls: np.ndarray) -> None:
        """A decision someone else drove instead of ``act`` (a person taking over from "bot
        drives me"): the delta memory sees its observation and the action history its
        nearest row, as training saw the recorded rows (optional ``Policy`` hook)."""
        if self.deltas:
            self.prev = np.asarray(observation, np.float32).copy()
        self.remember(int(np.argmin(np.abs(self.table - np.asarray(controls, np.float32)).sum(axis=1))))


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_positive_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0


def _int_field(net: dict, key: str, where: str, lo: int, hi: int, default: int) -> int:
    v = net.get(key, default)
    if not _is_int(v) or not lo <= v <= hi:
        raise CheckpointError(f"{where}: network.{key} must be a whole number in {lo}..{hi}, got {v!r}")
    return int(v)


def _widths(net: dict, key: str, where: str) -> tuple[int, ...]:
    """A list of hidden-layer widths (positive whole numbers)."""
    v = net.get(key)
    if not isinstance(v, list) or not all(_is_int(h) and h > 0 for h in v):
        raise CheckpointError(f"{where}: network.{key} must be a list of layer widths, got {v!r}")
    return tuple(int(h) for h in v)


def _row_map(net: dict, key: str, n_rows: int, n_combos: int, where: str) -> np.ndarray:
    """A split net's table-row -> head-output index map: one whole number per row, in range."""
    v = net.get(key)
    if (not isinstance(v, list) or len(v) != n_rows or not all(_is_int(i) and 0 <= i < n_combos for i in v)):
        raise CheckpointError(f"{where}: network.{key} must list, for each of the {n_rows} action rows, "
                              f"an output index in 0..{n_combos - 1}")
    return np.asarray(v, np.int64)


def _mlp_chain(t: dict[str, np.ndarray], prefix: str, hidden: tuple[int, ...], n_in: int, n_out: int | None,
               where: str, used: list[str], out: str | None = "out") -> list[tuple[np.ndarray, np.ndarray]]:
    """(W^T, b) per layer of ``{prefix}hidden.{i}`` (widths ``hidden``) then ``{prefix}{out}``
    (``out=None``: no output layer), every shape checked against the one before it: the
    first layer reads ``n_in`` inputs, the output layer has ``n_out`` (None: any) outputs.
    The names read are appended to ``used``."""
    names = [f"{prefix}hidden.{i}" for i in range(len(hidden))] + ([prefix + out] if out is not None else [])
    widths = list(hidden) + ([n_out] if out is not None else [])
    layers = []
    prev = n_in
    for name, width in zip(names, widths):
        w, b = (t.get(f"{name}.{part}") for part in ("weight", "bias"))
        if w is None or b is None:
            raise CheckpointError(f"{where}: missing tensor {name + ('.weight' if w is None else '.bias')!r} "
                                  f"for its network description")
        if w.ndim != 2 or w.shape[1] != prev or (width is not None and w.shape[0] != width):
            raise CheckpointError(f"{where}: tensor {name}.weight has shape {tuple(w.shape)}, its network "
                                  f"description needs ({'any' if width is None else width}, {prev})")
        if b.shape != (w.shape[0],):
            raise CheckpointError(f"{where}: tensor {name}.bias has shape {tuple(b.shape)}, needs ({w.shape[0]},)")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise CheckpointError(f"{where}: tensor {name} holds NaN or infinity")
        used += [f"{name}.weight", f"{name}.bias"]
        layers.append((np.ascontiguousarray(w.T), b.copy()))
        prev = w.shape[0]
    return layers


def _mlp_forward(h: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    for i, (w, b) in enumerate(layers):
        h = h @ w + b
        if i < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return h


def _log_softmax(z: np.ndarray) -> np.ndarray:
    z = z - z.max()
    return z - np.log(np.exp(z).sum())


def load_policy(path: str | os.PathLike, arena: str, spec: str | None = None) -> QPolicy:
    return QPolicy(load_checkpoint(path, arena), spec=spec)


def policy_from_spec(arena: str, arg: str | None, spec: str) -> QPolicy:
    """``SPEC_KINDS`` factory: ``dqn:PATH`` or a bare ``PATH.safetensors``."""
    path = arg if spec.startswith("dqn:") else spec
    if not path:
        raise CheckpointError(f"{spec!r}: give a checkpoint path, e.g. dqn:static/bots/tank_dqn{SUFFIX}")
    if not spec.startswith("dqn:") and read_metadata(path).get("algorithm") in SAMPLED_ALGORITHMS:
        # imitation nets model a stochastic teacher: a bare path plays them as trained, sampled
        from agents.bc import sampling_policy_from_spec

        return sampling_policy_from_spec(arena, path, spec)
    return load_policy(path, arena, spec=spec)


def shipped_bots(arena: str | None = None, root: str | os.PathLike | None = None) -> list[tuple[str, str]]:
    """(friendly name, spec) of the checkpoints in ``static/bots/`` that fit ``arena``."""
    root = Path(root) if root else SHIPPED_BOTS
    out = []
    for p in sorted(root.glob(f"*{SUFFIX}")):
        try:
            meta = read_metadata(p)
            if arena is not None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    validate_against_arena(meta, arena)
        except CheckpointError:
            continue
        out.append((meta.get("name") or p.stem, str(p)))
    return out
