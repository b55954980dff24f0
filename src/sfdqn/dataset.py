"""The offline dataset of units <s, a, r, s'> (Algorithm 1, Sec. III-C). Chapters 4-6.

The paper never lets an untrained network drive the robot: a behaviour policy collects units
<s, a, r, s'> and SFDQN learns offline from them (Algorithm 2). This module is the container and
file format every training run reads; the collection loop lives beside the simulator.

Each frame once
---------------
Where collection is sequential, s' of one unit is s of the next. So frames (image, joints,
ContactRate, simulator ground truth) are stored once, in arrays of length F, and a unit i points
at its frames: s = frame ``obs_index[i]``, s' = frame ``next_obs_index[i]``.

=====================  ================  ======================================================
array                  shape, dtype      meaning
=====================  ================  ======================================================
images                 (F, 48, 64) u8    preprocessed 64x48 grayscale frame (Sec. III-A)
joints                 (F, 10) f32       joints 1..5 positions (rad), then velocities (rad/s)
contact_rates          (F,) f32          ContactRate (Eq. 1) of the frame, per mille
penetration            (F,) f32          simulator ground truth: max gel penetration, mm
probe_contact_rates    (F, 9) f32        ground truth: ContactRate each action would give from
                                         this frame's state (NaN where not computed)
obs_index              (N,) i64          frame of s
next_obs_index         (N,) i64          frame of s'
action                 (N,) i64          0..8 (Sec. III-B)
reward                 (N,) f32          Eq. 2 of ContactRate(s')
terminated             (N,) bool         s' is terminal (unsafe contact): no bootstrap
truncated              (N,) bool         the episode was cut after this unit; s' bootstraps
episode                (N,) i64          episode id, non-decreasing
=====================  ================  ======================================================

One optional array is kept per *episode*: ``backgrounds`` (E, 48, 64) u8, the no-contact image
that the episode's ContactRate (Eq. 1) was computed against (Sec. III-A: stored at reset), by
episode id (E > the largest id). The collection records it (:func:`sfdqn.behaviour.collect`);
a hand-built dataset may leave it out (None). The network never reads it unless it reads the
subtraction image or the mask (:class:`sfdqn.networks.NetworkConfig` ``image_input``,
:func:`sfdqn.inputs.dataset_input`), and then it reads the transformed images, which
:meth:`OfflineDataset.checksum` covers; so :meth:`~OfflineDataset.checksum`, the key of the
training runs, covers the arrays of the table and the file's checksum covers the backgrounds
too.

File format (version 3)
-----------------------
One ``.npz`` file (uncompressed zip of ``.npy`` arrays, read with ``allow_pickle=False``): the
arrays above, ``backgrounds`` where the dataset has them, plus ``__format_version__`` (int64
scalar), ``__meta__`` (UTF-8 JSON as uint8) and ``__checksum__`` (as uint8, the hex SHA-256 of
every array's name, dtype, shape and bytes, then of the bytes of ``__meta__``, then of the
backgrounds: the meta holds the action subsets that training reads, so it is covered too).
Files of versions 1 (checksum without the meta) and 2 (no backgrounds) are refused with a
message that says so; the results store collects them again (the same numbers, now with the
backgrounds).
:meth:`OfflineDataset.save` writes a temporary file in the target folder and renames it over the
target (``os.replace``), so a crash never leaves a half-written dataset under the real name.
:meth:`OfflineDataset.load` refuses, with a ``ValueError`` naming the problem, a truncated file, a
flipped byte, another format version, a missing or extra array, or values out of range.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sfdqn.actions import NUM_ACTIONS, ActionSubsets, joint_steps
from sfdqn.behaviour_rules import BehaviourConfig, select_action
from sfdqn.config import ContactConfig, RewardConfig, check_ints, check_reals
from sfdqn.fileio import atomic_write
from sfdqn.reward import MAX_CONTACT_RATE
from sfdqn.reward import reward as eq2_reward
from sfdqn.sim.youbot import NUM_JOINTS

__all__ = [
    "DATASET_FORMAT_VERSION",
    "DatasetConfig",
    "OfflineDataset",
    "SyntheticConfig",
    "synthetic_action_subsets",
    "synthetic_dataset",
    "true_good_actions",
]

DATASET_FORMAT_VERSION: int = 3
"""Version of the file layout written by :meth:`OfflineDataset.save`. Bump on any change.
2: the file's checksum covers ``__meta__`` too. 3: the episodes' ``backgrounds``."""

IMAGE_SHAPE: tuple[int, int] = ContactConfig().image_shape
"""NumPy shape of a preprocessed frame, (48, 64): the paper's 64x48 is width x height
(Sec. III-A)."""

NUM_JOINT_FEATURES: int = 2 * NUM_JOINTS
"""10: 5 joint positions then 5 joint velocities (Sec. III-B: "the angular and velocity
values")."""

_FRAME_ARRAYS: dict[str, tuple[type, tuple[int, ...]]] = {
    "images": (np.uint8, IMAGE_SHAPE),
    "joints": (np.float32, (NUM_JOINT_FEATURES,)),
    "contact_rates": (np.float32, ()),
    "penetration": (np.float32, ()),
    "probe_contact_rates": (np.float32, (NUM_ACTIONS,)),
}
_UNIT_ARRAYS: dict[str, tuple[type, tuple[int, ...]]] = {
    "obs_index": (np.int64, ()),
    "next_obs_index": (np.int64, ()),
    "action": (np.int64, ()),
    "reward": (np.float32, ()),
    "terminated": (np.bool_, ()),
    "truncated": (np.bool_, ()),
    "episode": (np.int64, ()),
}
_ARRAYS = {**_FRAME_ARRAYS, **_UNIT_ARRAYS}
_JOINTS_3_4_POSITION = slice(2, 4)  # joint features: positions of joints 1..5, then velocities
_JOINTS_3_4_VELOCITY = slice(NUM_JOINTS + 2, NUM_JOINTS + 4)
_VERSION_KEY = "__format_version__"
_META_KEY = "__meta__"
_CHECKSUM_KEY = "__checksum__"
_BACKGROUNDS_KEY = "backgrounds"


@dataclass(frozen=True)
class DatasetConfig:
    """Size and split of the offline dataset (Algorithm 1, Algorithm 2 line 3). Chapter 4.

    Attributes:
        num_units: N, units <s, a, r, s'> collected. Sec. IV-C: 12,000.
        test_fraction: Share of units that go to D_test. Assumption: the paper splits D into
            D_train and D_test without a ratio; 0.2 is the common 80/20 hold-out.
        split_block_units: Longest run of consecutive units kept together by the split, units.
            Assumption: whole episodes are the split's groups (consecutive frames of one
            episode are near-identical and would leak between D_train and D_test); an episode
            longer than this is cut into blocks of this many units so that a dataset with few
            long episodes can still be split near ``test_fraction``. 100 units is long against
            the few-unit memory of the contact dynamics.
        val_fraction: Share of D_train's units carved out, by the same grouped split, as D_val:
            the validation set on which a run's "best" weights are chosen (never D_test, on
            which they are reported). Assumption: the paper reports its learning curves on
            D_test and says nothing of how a model is selected; 0.1 of D_train (about 960
            units at N = 12,000) is enough to rank evaluations and costs D_train little.
    """

    num_units: int = 12_000
    test_fraction: float = 0.2
    split_block_units: int = 100
    val_fraction: float = 0.1

    def __post_init__(self) -> None:
        check_ints(self, "num_units", "split_block_units", low=1)
        for name in ("test_fraction", "val_fraction"):
            check_reals(self, name, low=0.0, high=1.0, low_open=True, high_open=True)

    @classmethod
    def paper(cls) -> DatasetConfig:
        """The paper's N = 12,000 (Sec. IV-C)."""
        return cls()

    @classmethod
    def smoke(cls) -> DatasetConfig:
        """A tiny dataset for tests and quick notebook runs (not a paper value)."""
        return cls(num_units=400, split_block_units=20)


def _json_ready(meta: Any) -> dict[str, Any]:
    if not isinstance(meta, dict):
        raise ValueError(f"meta must be a dict, got {type(meta).__name__}")
    try:
        text = json.dumps(meta, sort_keys=True, allow_nan=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"meta must be JSON-serialisable: {exc}") from exc
    return json.loads(text)


@dataclass(frozen=True)
class OfflineDataset:
    """Units <s, a, r, s'> over frames stored once (see the module docstring for the table).

    Construction validates shapes, dtypes, ranges and indices and raises ``ValueError`` naming
    the first problem found. Arrays are made read-only so that a dataset cannot change under a
    training run.
    """

    images: NDArray[np.uint8]  # (F, 48, 64)
    joints: NDArray[np.float32]  # (F, 10)
    contact_rates: NDArray[np.float32]  # (F,)
    penetration: NDArray[np.float32]  # (F,)
    probe_contact_rates: NDArray[np.float32]  # (F, 9)
    obs_index: NDArray[np.int64]  # (N,)
    next_obs_index: NDArray[np.int64]  # (N,)
    action: NDArray[np.int64]  # (N,)
    reward: NDArray[np.float32]  # (N,)
    terminated: NDArray[np.bool_]  # (N,)
    truncated: NDArray[np.bool_]  # (N,)
    episode: NDArray[np.int64]  # (N,)
    meta: dict[str, Any] = field(default_factory=dict)
    backgrounds: NDArray[np.uint8] | None = None  # (E, 48, 64), by episode id

    def __post_init__(self) -> None:
        for name, (dtype, tail) in _ARRAYS.items():
            value = getattr(self, name)
            if not isinstance(value, np.ndarray):
                raise ValueError(f"{name} must be a NumPy array, got {type(value).__name__}")
            if value.dtype != np.dtype(dtype):
                raise ValueError(f"{name} must have dtype {np.dtype(dtype)}, got {value.dtype}")
            if value.ndim != 1 + len(tail) or value.shape[1:] != tail:
                want = ("n", *tail)
                raise ValueError(f"{name} must have shape {want}, got {value.shape}")
            value = np.ascontiguousarray(value)
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        object.__setattr__(self, "meta", _json_ready(self.meta))
        if self.backgrounds is not None:
            bg = self.backgrounds
            if not isinstance(bg, np.ndarray) or bg.dtype != np.uint8:
                raise ValueError(
                    "backgrounds must be a uint8 NumPy array (one no-contact image per episode)"
                )
            if bg.ndim != 3 or bg.shape[1:] != IMAGE_SHAPE:
                raise ValueError(f"backgrounds must have shape (E, *{IMAGE_SHAPE}), got {bg.shape}")
            if len(self.episode) and int(self.episode.max()) >= len(bg):
                raise ValueError(
                    f"backgrounds holds {len(bg)} episode(s), the units reach episode "
                    f"{int(self.episode.max())}"
                )
            bg = np.ascontiguousarray(bg)
            bg.flags.writeable = False
            object.__setattr__(self, "backgrounds", bg)
        self._validate()

    def _validate(self) -> None:
        num_frames, num_units = self.num_frames, self.num_units
        for name in _FRAME_ARRAYS:
            if len(getattr(self, name)) != num_frames:
                raise ValueError(
                    f"{name} has {len(getattr(self, name))} frames, images has {num_frames}"
                )
        for name in _UNIT_ARRAYS:
            if len(getattr(self, name)) != num_units:
                raise ValueError(
                    f"{name} has {len(getattr(self, name))} units, obs_index has {num_units}"
                )
        if not np.all(np.isfinite(self.joints)):
            raise ValueError("joints contains NaN or infinite values")
        rates = self.contact_rates
        if not np.all(np.isfinite(rates)) or np.any(rates < 0) or np.any(rates > MAX_CONTACT_RATE):
            raise ValueError("contact_rates must be finite and lie in [0, 1000] (Eq. 1)")
        if not np.all(np.isfinite(self.penetration)) or np.any(self.penetration < 0):
            raise ValueError("penetration must be finite and non-negative (mm)")
        probe = self.probe_contact_rates
        known = probe[~np.isnan(probe)]
        if np.any(~np.isfinite(known)) or np.any(known < 0) or np.any(known > MAX_CONTACT_RATE):
            raise ValueError("probe_contact_rates must be NaN or lie in [0, 1000] (Eq. 1)")
        for name in ("obs_index", "next_obs_index"):
            index = getattr(self, name)
            if np.any(index < 0) or np.any(index >= num_frames):
                raise ValueError(f"{name} must lie in [0, {num_frames}) (frame indices)")
        if np.any(self.action < 0) or np.any(self.action >= NUM_ACTIONS):
            raise ValueError(f"action must lie in 0..{NUM_ACTIONS - 1}")
        if not np.all(np.isfinite(self.reward)):
            raise ValueError("reward contains NaN or infinite values")
        if np.any(np.diff(self.episode) < 0):
            raise ValueError("episode ids must be non-decreasing")
        if np.any(self.episode < 0):
            raise ValueError("episode ids must be non-negative")

    # ------------------------------------------------------------------ views
    @property
    def num_frames(self) -> int:
        """F, frames stored."""
        return len(self.images)

    @property
    def num_units(self) -> int:
        """N, units <s, a, r, s'>."""
        return len(self.obs_index)

    def __len__(self) -> int:
        return self.num_units

    @property
    def contact_rate(self) -> NDArray[np.float32]:
        """ContactRate of s per unit, (N,)."""
        return self.contact_rates[self.obs_index]

    @property
    def next_contact_rate(self) -> NDArray[np.float32]:
        """ContactRate of s' per unit, (N,)."""
        return self.contact_rates[self.next_obs_index]

    @property
    def obs_image(self) -> NDArray[np.uint8]:
        """Image of s per unit, (N, 48, 64) (a copy: prefer ``images[obs_index]`` lazily)."""
        return self.images[self.obs_index]

    @property
    def num_episodes(self) -> int:
        """Distinct episode ids."""
        return len(np.unique(self.episode))

    def frame_episodes(self) -> NDArray[np.int64]:
        """The episode id of each frame, (F,), from the units that use it.

        Every frame is s or s' of some unit, and all units that use a frame belong to one
        episode (a frame is recorded once, in one episode).

        Raises:
            ValueError: A frame belongs to no unit, or to units of two episodes.
        """
        frames = np.concatenate([self.obs_index, self.next_obs_index])
        episodes = np.concatenate([self.episode, self.episode])
        out = np.full(self.num_frames, -1, dtype=np.int64)
        out[frames] = episodes
        if np.any(out < 0):
            raise ValueError(f"{int(np.sum(out < 0))} frame(s) of the dataset belong to no unit")
        if not np.array_equal(out[frames], episodes):
            raise ValueError("a frame of the dataset is used by units of two episodes")
        return out

    def frame_backgrounds(self) -> NDArray[np.uint8]:
        """The background of each frame's episode, (F, 48, 64) (a new array).

        Raises:
            ValueError: The dataset has no ``backgrounds`` (a hand-built one), or a frame
                belongs to no unit or to units of two episodes (:meth:`frame_episodes`).
        """
        if self.backgrounds is None:
            raise ValueError(
                "this dataset has no backgrounds (the no-contact image of each episode): "
                "collect it with sfdqn.behaviour.collect"
            )
        return self.backgrounds[self.frame_episodes()]

    # ------------------------------------------------------------------ selection
    def subset(self, unit_indices: ArrayLike) -> OfflineDataset:
        """The dataset of the given units, with only the frames they use.

        Args:
            unit_indices: Unit positions in ``0..N-1``; taken in increasing order (so that
                episode ids stay non-decreasing); duplicates are refused.

        Returns:
            A self-contained dataset; frames are re-indexed, ``meta`` is copied.
        """
        idx = np.asarray(unit_indices)
        if idx.size == 0:
            idx = idx.astype(np.int64)
        if idx.ndim != 1 or idx.dtype.kind not in "iu":
            raise ValueError("unit_indices must be a 1-D array of integers")
        idx = idx.astype(np.int64)
        if np.any(idx < 0) or np.any(idx >= self.num_units):
            raise ValueError(f"unit_indices must lie in [0, {self.num_units})")
        unique = np.unique(idx)
        if len(unique) != len(idx):
            raise ValueError("unit_indices contains duplicates")
        frames, inverse = np.unique(
            np.concatenate([self.obs_index[unique], self.next_obs_index[unique]]),
            return_inverse=True,
        )
        inverse = inverse.astype(np.int64)
        units = {name: getattr(self, name)[unique] for name in _UNIT_ARRAYS}
        units["obs_index"] = inverse[: len(unique)]
        units["next_obs_index"] = inverse[len(unique) :]
        return OfflineDataset(
            **{name: getattr(self, name)[frames] for name in _FRAME_ARRAYS},
            **units,
            meta=dict(self.meta),
            backgrounds=self.backgrounds,  # by episode id: the subset keeps the ids
        )

    def split_groups(self, block_units: int) -> NDArray[np.int64]:
        """Group id per unit for :meth:`split`: episodes, cut into blocks of ``block_units``.

        Units of a group are consecutive; a new group starts at every episode change and after
        every ``block_units`` units of one episode.
        """
        if block_units < 1:
            raise ValueError(f"block_units must be >= 1, got {block_units}")
        if self.num_units == 0:
            return np.zeros(0, dtype=np.int64)
        new_episode = np.r_[True, self.episode[1:] != self.episode[:-1]]
        episode_start = np.maximum.accumulate(np.where(new_episode, np.arange(self.num_units), 0))
        position = np.arange(self.num_units) - episode_start
        new_group = new_episode | (position % block_units == 0)
        return np.cumsum(new_group).astype(np.int64) - 1

    def split(
        self,
        test_fraction: float,
        rng: np.random.Generator,
        *,
        block_units: int = DatasetConfig.split_block_units,
    ) -> tuple[OfflineDataset, OfflineDataset]:
        """D_train and D_test (Algorithm 2, line 3), split by whole groups of consecutive units.

        A random split of single units would put a frame in D_test whose near-identical
        neighbour (one action away, often the very same frame as the neighbour's s') is in
        D_train, and the test precision would measure memory. So the split keeps whole episodes
        together, cut into blocks of at most ``block_units`` units (:meth:`split_groups`);
        groups are shuffled with ``rng`` and given to D_test until it holds at least
        ``test_fraction`` of the units. Only a block border inside an episode can put the same
        frame (s' of one block's last unit is s of the next block's first) on both sides.

        Args:
            test_fraction: Target share of units in D_test, in (0, 1).
            rng: Randomness for the shuffle of groups.
            block_units: Longest group inside one episode, units.

        Returns:
            ``(train, test)``: disjoint in units, together all units, both non-empty.
        """
        if not 0.0 < test_fraction < 1.0:
            raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
        groups = self.split_groups(block_units)
        num_groups = int(groups.max()) + 1 if len(groups) else 0
        if num_groups < 2:
            raise ValueError(
                f"cannot split {self.num_units} units in {num_groups} group(s): need at least 2 "
                "episodes or blocks (lower block_units)"
            )
        sizes = np.bincount(groups, minlength=num_groups)
        order = rng.permutation(num_groups)
        target = test_fraction * self.num_units
        reached = np.cumsum(sizes[order]) >= target
        num_test = min(int(np.argmax(reached)) + 1, num_groups - 1)
        is_test = np.zeros(num_groups, dtype=bool)
        is_test[order[:num_test]] = True
        unit_is_test = is_test[groups]
        return (
            self.subset(np.flatnonzero(~unit_is_test)),
            self.subset(np.flatnonzero(unit_is_test)),
        )

    # ------------------------------------------------------------------ files
    def arrays(self) -> dict[str, NDArray]:
        """The data arrays by name (no meta), in the file's order."""
        return {name: getattr(self, name) for name in _ARRAYS}

    def checksum(self) -> str:
        """Hex SHA-256 of every array's name, dtype, shape and bytes, in a fixed order.

        The fingerprint of the data (training runs are keyed by it): the arrays of the module's
        table, not the episodes' backgrounds (the network reads them only through transformed
        images, which this covers); the file's checksum adds the meta and the backgrounds (see
        the module docstring).
        """
        found = self.__dict__.get("_checksum")  # the arrays are read-only: computed once
        if found is None:
            found = _checksum(self.arrays())
            object.__setattr__(self, "_checksum", found)
        return found

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the dataset to one ``.npz`` file, atomically (temporary file + rename).

        Args:
            path: Target file; its folder must exist. Conventionally ``data/<name>.npz``.
        """
        path = Path(path)
        payload = dict(self.arrays())
        if self.backgrounds is not None:
            payload[_BACKGROUNDS_KEY] = self.backgrounds
        payload[_VERSION_KEY] = np.asarray(DATASET_FORMAT_VERSION, dtype=np.int64)
        meta = json.dumps(self.meta, sort_keys=True).encode("utf-8")
        payload[_META_KEY] = np.frombuffer(meta, dtype=np.uint8)
        checksum = _checksum(self.arrays(), meta, self.backgrounds)
        payload[_CHECKSUM_KEY] = np.frombuffer(checksum.encode("ascii"), dtype=np.uint8)
        atomic_write(path, lambda handle: np.savez(handle, **payload))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> OfflineDataset:
        """Read and validate a dataset written by :meth:`save`.

        Raises:
            FileNotFoundError: No file at ``path``.
            ValueError: The file is truncated or corrupt, has another format version, lacks or
                adds an array, fails its checksum, or holds values out of range; the message
                names the problem and the file.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no dataset file at {path}")
        raw = path.read_bytes()
        if not raw.startswith(b"PK\x03\x04"):
            raise ValueError(
                f"{path}: not a readable dataset file (truncated or corrupt): it does not start "
                f"as a zip archive (first bytes {raw[:4]!r})"
            )
        try:
            with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
                stored = {key: npz[key] for key in npz.files}
        except Exception as exc:  # any failure to parse the file: truncated or corrupt
            raise ValueError(
                f"{path}: not a readable dataset file (truncated or corrupt): {exc}"
            ) from exc
        if _VERSION_KEY not in stored:
            raise ValueError(f"{path}: no {_VERSION_KEY} entry: not an sfdqn dataset file")
        version = stored.pop(_VERSION_KEY)
        if version.shape != () or version.dtype.kind not in "iu":
            raise ValueError(f"{path}: malformed {_VERSION_KEY}")
        if int(version) != DATASET_FORMAT_VERSION:
            why = {
                1: " (its checksum does not cover the meta)",
                2: " (it has no backgrounds)",
            }.get(int(version), "")
            raise ValueError(
                f"{path}: dataset format version {int(version)}{why}, this code reads version "
                f"{DATASET_FORMAT_VERSION} (collect it again)"
            )
        missing = sorted((set(_ARRAYS) | {_META_KEY, _CHECKSUM_KEY}) - set(stored))
        if missing:
            raise ValueError(f"{path}: missing array(s) {missing}")
        backgrounds = stored.pop(_BACKGROUNDS_KEY, None)
        extra = sorted(set(stored) - set(_ARRAYS) - {_META_KEY, _CHECKSUM_KEY})
        if extra:
            raise ValueError(f"{path}: unexpected array(s) {extra}")
        meta_bytes = stored.pop(_META_KEY)
        if meta_bytes.dtype != np.uint8 or meta_bytes.ndim != 1:
            raise ValueError(f"{path}: malformed {_META_KEY} entry")
        meta_bytes = meta_bytes.tobytes()
        try:
            checksum = stored.pop(_CHECKSUM_KEY).tobytes().decode("ascii")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: corrupt checksum entry: {exc}") from exc
        for name, (dtype, _tail) in _ARRAYS.items():
            if stored[name].dtype != np.dtype(dtype):
                raise ValueError(
                    f"{path}: {name} has dtype {stored[name].dtype}, expected {np.dtype(dtype)}"
                )
        if backgrounds is not None and backgrounds.dtype != np.uint8:
            raise ValueError(f"{path}: backgrounds has dtype {backgrounds.dtype}, expected uint8")
        actual = _checksum({name: stored[name] for name in _ARRAYS}, meta_bytes, backgrounds)
        if actual != checksum:
            raise ValueError(
                f"{path}: checksum mismatch (stored {checksum[:12]}..., computed "
                f"{actual[:12]}...): the file was modified or corrupted"
            )
        try:
            meta = json.loads(meta_bytes.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: corrupt meta entry: {exc}") from exc
        try:
            return cls(
                **{name: stored[name] for name in _ARRAYS}, meta=meta, backgrounds=backgrounds
            )
        except ValueError as exc:
            raise ValueError(f"{path}: invalid dataset: {exc}") from exc


def _checksum(
    arrays: dict[str, NDArray], meta: bytes | None = None, backgrounds: NDArray | None = None
) -> str:
    """SHA-256 of the arrays (name, dtype, shape, bytes) in order, ``meta``, ``backgrounds``."""
    digest = hashlib.sha256()
    for name in _ARRAYS:
        value = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}|{value.dtype.str}|{value.shape}|".encode())
        digest.update(value.tobytes())
    if meta is not None:
        digest.update(f"{_META_KEY}|{len(meta)}|".encode())
        digest.update(meta)
    if backgrounds is not None:
        value = np.ascontiguousarray(backgrounds)
        digest.update(f"{_BACKGROUNDS_KEY}|{value.dtype.str}|{value.shape}|".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def _band_distance(rates: NDArray[np.float64], reward_cfg: RewardConfig) -> NDArray[np.float64]:
    """Distance of ContactRate to the band [cr_min, cr_max]; 0 inside."""
    return np.maximum(np.maximum(reward_cfg.cr_min - rates, rates - reward_cfg.cr_max), 0.0)


def true_good_actions(
    probe_contact_rates: OfflineDataset | ArrayLike,
    contact_rates: ArrayLike | None = None,
    reward_cfg: RewardConfig | None = None,
) -> NDArray[np.bool_]:
    """The ground truth of good actions per frame, from the simulator's probes (Sec. V-B).

    With ``cr`` the ContactRate of a state, ``p_a`` the ContactRate action ``a`` would produce
    from it (simulated from the exact state), and ``d(x)`` the distance of ``x`` to the band
    ``[cr_min, cr_max]`` (0 inside), action ``a`` is good when

    * ``cr`` is in the band and ``p_a`` is in the band too (the contact stays desired), or
    * ``cr`` is outside the band and ``d(p_a) < d(cr)`` (the contact moves toward the band,
      possibly into it; overshooting past the band to a larger distance is not good).

    This is the paper's rule (below: increase, inside: trivial change, above: decrease) with
    the effect of each action measured instead of assumed. A NaN probe (not computed) is never
    good.

    Args:
        probe_contact_rates: An :class:`OfflineDataset` (its ``probe_contact_rates`` and
            ``contact_rates`` are used), or an (F, 9) array.
        contact_rates: (F,) ContactRate of each state; required with an array.
        reward_cfg: The band; the paper's [20, 40] by default.

    Returns:
        (F, 9) bool.
    """
    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    if isinstance(probe_contact_rates, OfflineDataset):
        if contact_rates is not None:
            raise ValueError("pass contact_rates only with a probe array, not with a dataset")
        probe = probe_contact_rates.probe_contact_rates.astype(np.float64)
        rates = probe_contact_rates.contact_rates.astype(np.float64)
    else:
        if contact_rates is None:
            raise ValueError("contact_rates is required when probe_contact_rates is an array")
        probe = np.asarray(probe_contact_rates, dtype=np.float64)
        rates = np.asarray(contact_rates, dtype=np.float64)
    if probe.ndim != 2 or probe.shape[1] != NUM_ACTIONS or rates.shape != probe.shape[:1]:
        raise ValueError(
            f"need probe_contact_rates (F, {NUM_ACTIONS}) and contact_rates (F,), got "
            f"{probe.shape} and {rates.shape}"
        )
    here = _band_distance(rates, reward_cfg)[:, None]
    with np.errstate(invalid="ignore"):
        there = _band_distance(probe, reward_cfg)
        good = np.where(here == 0.0, there == 0.0, there < here)
    return good & ~np.isnan(probe)


# ---------------------------------------------------------------------- synthetic data
@dataclass(frozen=True)
class SyntheticConfig:
    """A toy world for tests and notebooks before the simulator lands.

    A contact blob whose area is set by the gel's penetration, and joint moves that change the
    penetration.

    Not a model of the youBot or the GelSight; every value is an assumption chosen so that the
    data have the paper's structure (ContactRate from a contact area, actions that increase,
    decrease or keep it, Algorithm 1's alternating rules, unsafe-contact termination).

    Attributes:
        rate_per_mm: Contact area per penetration, ContactRate per mm. Assumption: area grows
            linearly with depth for a sphere pressed into a flat gel (Hertz); 100 per mille/mm
            puts the band [20, 40] at 0.2-0.4 mm.
        step_mm: Penetration change per joint step (each of joints 3 and 4 adds its sign times
            this), mm. Assumption: about 8 ContactRate per step, so the band is 2-3 steps wide.
        noise_mm: Standard deviation of the penetration change's noise, mm. Assumption.
        start_max_mm: A new episode starts at a uniform penetration in [0, this], mm.
            Assumption: covers below, inside and above the band.
        unsafe_rate: ContactRate above which contact is unsafe and the episode terminates.
            Assumption: the paper's dataset held no state above 300 (Sec. V-A).
        max_episode_units: Units after which an episode is truncated. Assumption.
        background_level: Grey level of the no-contact gel, 0-255. Assumption.
        contact_level: Grey level added inside the contact blob, 0-255. Assumption.
        pixel_noise: Standard deviation of the image noise, grey levels. Assumption; kept
            small so the blob area alone sets ContactRate.
        joint_step_rad: Joint move per action step, rad. Assumption (only labels the joints).
        action_period_s: Time per action, s; joint velocity = move / period. Assumption.
        behaviour: The alternation of Algorithm 1's two rules, the one the simulated collection
            uses (:class:`sfdqn.behaviour.BehaviourConfig`: ``units_num % 10 >= 5`` takes the
            complete random rule).
    """

    rate_per_mm: float = 100.0
    step_mm: float = 0.08
    noise_mm: float = 0.01
    start_max_mm: float = 1.0
    unsafe_rate: float = 300.0
    max_episode_units: int = 200
    background_level: float = 100.0
    contact_level: float = 80.0
    pixel_noise: float = 2.0
    joint_step_rad: float = 0.01
    action_period_s: float = 0.5
    behaviour: BehaviourConfig = field(default_factory=BehaviourConfig)


def synthetic_action_subsets() -> ActionSubsets:
    """A_ic, A_dc, A_uc of the synthetic world, where a move changes depth by ``s3 + s4`` steps."""
    effect = {a: sum(joint_steps(a)) for a in range(NUM_ACTIONS)}
    return ActionSubsets(
        increase=frozenset(a for a, e in effect.items() if e > 0),
        decrease=frozenset(a for a, e in effect.items() if e < 0),
        unchanged=frozenset(a for a, e in effect.items() if e == 0),
    )


def synthetic_dataset(
    num_units: int,
    rng: np.random.Generator,
    *,
    cfg: SyntheticConfig | None = None,
    reward_cfg: RewardConfig | None = None,
) -> OfflineDataset:
    """A plausible, learnable dataset from the toy world of :class:`SyntheticConfig`.

    Frames show a bright disc at the image centre whose pixel count is the ContactRate; the
    actions are Algorithm 1's behaviour policy itself (:func:`sfdqn.behaviour.select_action`
    with :func:`synthetic_action_subsets`, ``units_num`` counted from 1: units 1-4 take the
    partial random rule, 5-9 the complete one, 10-14 the partial one, and so on); probes give
    the noise-free ContactRate of each action. Deterministic for a given ``rng`` state.

    Args:
        num_units: N, units to make (>= 1).
        rng: Source of every random number.
        cfg: The toy world.
        reward_cfg: The band and Eq. 2's reward.
    """
    if num_units < 1:
        raise ValueError(f"num_units must be >= 1, got {num_units}")
    cfg = SyntheticConfig() if cfg is None else cfg
    reward_cfg = RewardConfig() if reward_cfg is None else reward_cfg
    rows, cols = IMAGE_SHAPE
    num_pixels = rows * cols
    yy, xx = np.mgrid[0:rows, 0:cols]
    dist2 = (yy - (rows - 1) / 2.0) ** 2 + (xx - (cols - 1) / 2.0) ** 2
    order = np.argsort(dist2, axis=None, kind="stable")
    subsets = synthetic_action_subsets()
    effect = np.array([sum(joint_steps(a)) for a in range(NUM_ACTIONS)], dtype=np.float64)
    joint_move = np.array([joint_steps(a) for a in range(NUM_ACTIONS)], dtype=np.float64)

    def pixels(depth: ArrayLike) -> NDArray[np.int64]:
        area = np.rint(cfg.rate_per_mm * np.asarray(depth) * num_pixels / MAX_CONTACT_RATE)
        return np.clip(area, 0, num_pixels).astype(np.int64)

    def rate_of(depth: float) -> float:
        return float(pixels(depth)) * MAX_CONTACT_RATE / num_pixels

    depths: list[float] = []
    joint_rows: list[NDArray[np.float64]] = []
    obs_index, next_index, actions, terminated, truncated, episodes = [], [], [], [], [], []
    episode, length = 0, 0
    joints = np.zeros(NUM_JOINT_FEATURES)

    def new_frame(depth: float, joint_state: NDArray[np.float64]) -> int:
        depths.append(depth)
        joint_rows.append(joint_state.copy())
        return len(depths) - 1

    current = new_frame(rng.uniform(0.0, cfg.start_max_mm), joints)
    for units_num in range(1, num_units + 1):
        rate = rate_of(depths[current])
        action = select_action(units_num, rate, subsets, rng, reward_cfg, cfg.behaviour)
        depth = max(
            depths[current] + cfg.step_mm * effect[action] + rng.normal(0.0, cfg.noise_mm), 0.0
        )
        move = joint_move[action] * cfg.joint_step_rad
        joints = joints.copy()
        joints[_JOINTS_3_4_POSITION] += move
        joints[_JOINTS_3_4_VELOCITY] = move / cfg.action_period_s
        nxt = new_frame(depth, joints)
        length += 1
        is_terminal = rate_of(depth) > cfg.unsafe_rate
        is_cut = not is_terminal and length >= cfg.max_episode_units
        obs_index.append(current)
        next_index.append(nxt)
        actions.append(action)
        terminated.append(is_terminal)
        truncated.append(is_cut)
        episodes.append(episode)
        current = nxt
        if is_terminal or is_cut:
            episode, length = episode + 1, 0
            joints = np.zeros(NUM_JOINT_FEATURES)
            current = new_frame(rng.uniform(0.0, cfg.start_max_mm), joints)

    depth_arr = np.asarray(depths)
    counts = pixels(depth_arr)
    blob = np.arange(num_pixels, dtype=np.int64)[None, :] < counts[:, None]
    flat = np.empty((len(depths), num_pixels), dtype=np.float32)
    flat[:, order] = np.where(blob, cfg.background_level + cfg.contact_level, cfg.background_level)
    flat += cfg.pixel_noise * rng.standard_normal(size=flat.shape, dtype=np.float32)
    images = np.clip(np.rint(flat), 0, 255).astype(np.uint8).reshape(-1, rows, cols)
    rates = (counts * MAX_CONTACT_RATE / num_pixels).astype(np.float32)
    probe_depth = np.maximum(depth_arr[:, None] + cfg.step_mm * effect[None, :], 0.0)
    probe = (pixels(probe_depth) * MAX_CONTACT_RATE / num_pixels).astype(np.float32)
    next_rates = rates[np.asarray(next_index, dtype=np.int64)]
    return OfflineDataset(
        images=images,
        joints=np.asarray(joint_rows, dtype=np.float32),
        contact_rates=rates,
        penetration=depth_arr.astype(np.float32),
        probe_contact_rates=probe,
        obs_index=np.asarray(obs_index, dtype=np.int64),
        next_obs_index=np.asarray(next_index, dtype=np.int64),
        action=np.asarray(actions, dtype=np.int64),
        reward=np.asarray(eq2_reward(next_rates.astype(np.float64), reward_cfg), np.float32),
        terminated=np.asarray(terminated, dtype=bool),
        truncated=np.asarray(truncated, dtype=bool),
        episode=np.asarray(episodes, dtype=np.int64),
        meta={
            "source": "synthetic",
            "synthetic_config": asdict(cfg),
            "reward_config": {f.name: getattr(reward_cfg, f.name) for f in fields(reward_cfg)},
            "format_version": DATASET_FORMAT_VERSION,
            "action_subsets": {
                name: sorted(getattr(subsets, name))
                for name in ("increase", "decrease", "unchanged")
            },
        },
    )
