"""The offline dataset of Algorithm 1 as a `Minari <https://minari.farama.org>`_ dataset. Chapter 4.

:class:`~sfdqn.dataset.OfflineDataset` stores each frame once and lets units point at their
frames; Minari stores episodes: T + 1 observations, T actions, rewards, terminations and
truncations. Algorithm 1 collects episodes one after another, so the units of an episode form a
chain (s' of one unit is s of the next) that ends in a termination (unsafe contact) or a
truncation (the behaviour policy cut the episode), and the conversion is exact:

=========================  ===================================================================
Minari                     from the offline dataset, episode ``e`` with units ``u_0 .. u_T-1``
=========================  ===================================================================
observations["tactile"]    ``images`` of frames ``obs_index[u_0], next_obs_index[u_0 .. T-1]``,
                           with a channel axis: (T + 1, 1, 48, 64) uint8, the observation space
                           of ``sfdqn/SurfaceFollow-v1``
observations["joints"]     ``joints`` of the same frames, (T + 1, 10) float32
actions                    ``action`` (T,) int64, 0..8 (Sec. III-B)
rewards                    ``reward`` (T,), Eq. 2 of ContactRate(s')
terminations, truncations  ``terminated``, ``truncated`` (T,) bool
infos["contact_rate"]      ContactRate (Eq. 1) of each observation, per mille, (T + 1,) float32
infos["penetration"]       the simulator's indentation of each observation, mm (T + 1,) float32
episode metadata           ``background``: the episode's no-contact image of Eq. 1, (48, 64)
                           uint8 (``dataset.storage.get_episode_metadata([e])``)
=========================  ===================================================================

The dataset's metadata holds the environment's spec (``recover_environment()`` makes the world
the data came from, :func:`sfdqn.env.env_config` reading its config back), the offline
dataset's :meth:`~sfdqn.dataset.OfflineDataset.checksum` as ``sfdqn_dataset_checksum``, the
package's version as ``sfdqn_version`` and the digest of its source files as
``sfdqn_source_digest``. Images are stored losslessly (no JPEG). A reader loads
it with::

    import minari                      # MINARI_DATASETS_PATH=data/minari
    dataset = minari.load_dataset("sfdqn/companion-v0")
"""

from __future__ import annotations

import contextlib
import os
import shutil
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sfdqn.dataset import OfflineDataset
from sfdqn.env import ENV_ID, EnvConfig

__all__ = [
    "MinariExport",
    "check_round_trip",
    "default_dataset_id",
    "episode_units",
    "export_minari",
    "load_minari",
    "minari_root",
]

_ID_PARTS = 2  # "namespace/name-vN"


@dataclass(frozen=True)
class MinariExport:
    """What :func:`export_minari` wrote.

    Attributes:
        dataset_id: The Minari id, ``namespace/name-vN``.
        path: The dataset's folder (``<root>/<dataset_id>``).
        episodes: Episodes written, one per episode of Algorithm 1.
        steps: Steps (units) written.
        checksum: The offline dataset's checksum, as the metadata states it.
    """

    dataset_id: str
    path: Path
    episodes: int
    steps: int
    checksum: str


def default_dataset_id(preset: str, name: str = "dataset") -> str:
    """``sfdqn/<preset>-v0`` for the preset's dataset, ``sfdqn/<preset>-<name>-v0`` otherwise."""
    stem = preset if name == "dataset" else f"{preset}-{name}"
    return f"sfdqn/{stem}-v0"


def minari_root(data_dir: Path) -> Path:
    """Where the export goes by default: ``minari/`` beside the presets' results folders."""
    return Path(data_dir) / "minari"


def _check_id(dataset_id: str) -> None:
    from minari.dataset.minari_dataset import parse_dataset_id

    if not isinstance(dataset_id, str) or dataset_id.count("/") != _ID_PARTS - 1:
        raise ValueError(f"a Minari dataset id is 'namespace/name-vN', got {dataset_id!r}")
    try:
        _, _, version = parse_dataset_id(dataset_id)
    except Exception as err:  # minari raises its own error types for a malformed id
        raise ValueError(f"not a Minari dataset id {dataset_id!r}: {err}") from None
    if version is None:
        raise ValueError(f"the Minari dataset id {dataset_id!r} needs a version: name-v0")
    if not all(c.isalnum() or c in "-_/" for c in dataset_id):
        raise ValueError(f"the Minari dataset id {dataset_id!r} may hold letters, digits, - _ /")


def episode_units(ds: OfflineDataset) -> Iterator[tuple[int, NDArray[np.int64]]]:
    """``(episode id, its units in order)`` for every episode; ``ValueError`` if not a chain.

    Every episode must be a run of consecutive units, each one's s' the next one's s, ending
    in a termination or a truncation and with neither before its end: what Algorithm 1
    collects. A dataset made of subsets (a split, say) is refused with the episode named.
    """
    ids = ds.episode
    if ds.num_units == 0:
        raise ValueError("the dataset has no units: nothing to export")
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], ds.num_units]
    seen: set[int] = set()
    for start, end in zip(starts, ends, strict=True):
        e = int(ids[start])
        if e in seen:
            raise ValueError(f"episode {e} is split into several runs of units: not a chain")
        seen.add(e)
        units = np.arange(start, end, dtype=np.int64)
        if not np.array_equal(ds.obs_index[units[1:]], ds.next_obs_index[units[:-1]]):
            raise ValueError(f"episode {e}: s' of a unit is not s of the next: not a chain")
        done = ds.terminated[units] | ds.truncated[units]
        if not done[-1] or done[:-1].any():
            raise ValueError(
                f"episode {e}: it must end in a termination or truncation, and only there"
            )
        yield e, units


def _buffers(ds: OfflineDataset) -> Iterator[tuple[Any, NDArray[np.uint8] | None]]:
    from minari.data_collector import EpisodeBuffer

    for e, units in episode_units(ds):
        frames = np.r_[ds.obs_index[units[0]], ds.next_obs_index[units]]
        buffer = EpisodeBuffer(
            observations={
                "joints": ds.joints[frames],
                "tactile": ds.images[frames][:, None],
            },
            actions=ds.action[units],
            rewards=ds.reward[units],
            terminations=ds.terminated[units],
            truncations=ds.truncated[units],
            infos={
                "contact_rate": ds.contact_rates[frames],
                "penetration": ds.penetration[frames],
            },
        )
        background = None if ds.backgrounds is None else ds.backgrounds[e]
        yield buffer, background


@contextlib.contextmanager
def _datasets_path(root: Path) -> Iterator[None]:
    """Minari's datasets folder (``MINARI_DATASETS_PATH``) set to ``root`` for a while."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def export_minari(
    ds: OfflineDataset,
    dataset_id: str,
    root: str | os.PathLike[str],
    *,
    env_cfg: EnvConfig,
    overwrite: bool = False,
    description: str | None = None,
    code_permalink: str | None = None,
) -> MinariExport:
    """Write ``ds`` as the Minari dataset ``dataset_id`` under ``root``; check it; return it.

    The dataset is built in a temporary folder under ``root`` and moved into place only when
    complete and read back equal (:func:`check_round_trip`), so a failed export leaves no
    dataset under the real name. An existing dataset of that id is refused unless
    ``overwrite``.

    Args:
        ds: The offline dataset (Algorithm 1's, whole: :func:`episode_units`).
        dataset_id: ``namespace/name-vN``, e.g. ``sfdqn/companion-v0``.
        root: Minari's datasets folder (what ``MINARI_DATASETS_PATH`` names when loading).
        env_cfg: The world the data was collected in: the spec ``recover_environment`` uses.
        overwrite: Replace an existing dataset of this id.
        description: The dataset's description (default: one naming Algorithm 1 and Eq. 2).
        code_permalink: A link to the versioned code that made the data, where there is one;
            the metadata names the package's version and source digest in any case.
    """
    import gymnasium as gym
    import minari
    from minari.namespace import create_namespace, list_local_namespaces

    import sfdqn
    from sfdqn.experiments.store import source_digest

    if not isinstance(ds, OfflineDataset):
        raise TypeError(f"ds must be an OfflineDataset, got {type(ds).__name__}")
    if not isinstance(env_cfg, EnvConfig):
        raise TypeError(f"env_cfg must be an EnvConfig, got {type(env_cfg).__name__}")
    _check_id(dataset_id)
    root = Path(root)
    final = root / dataset_id
    if final.exists() and not overwrite:
        raise FileExistsError(f"{final} exists: pass overwrite=True (--overwrite) to replace it")
    buffers = list(_buffers(ds))  # checks the chains before anything is written
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    env = gym.make(ENV_ID, cfg=env_cfg)
    try:
        with _datasets_path(tmp), warnings.catch_warnings():
            # no e-mail to give, and a permalink only where the caller has one: the
            # metadata's sfdqn_version and sfdqn_source_digest name the code instead
            warnings.filterwarnings("ignore", "`(author_email|code_permalink)` is set to None")
            made = minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=[b for b, _ in buffers],
                env=env,
                eval_env=env,
                algorithm_name="sfdqn behaviour policy (Algorithm 1)",
                author="sfdqn",
                code_permalink=code_permalink,
                description=description
                or "Units <s, a, r, s'> of the behaviour policy of Algorithm 1 (Lu, Wang, Luo) "
                "in sfdqn's simulated youBot + GelSight world; rewards of Eq. 2.",
                data_format="hdf5",
                jpeg_encoding=False,
            )
            backgrounds = [{"background": bg} for _, bg in buffers if bg is not None]
            if backgrounds:
                made.storage.update_episode_metadata(backgrounds, range(len(backgrounds)))
            made.storage.update_metadata(
                {
                    "sfdqn_version": sfdqn.__version__,
                    "sfdqn_source_digest": source_digest(),
                    "sfdqn_dataset_checksum": ds.checksum(),
                }
            )
            check_round_trip(ds, minari.load_dataset(dataset_id))
        with _datasets_path(root):
            namespace = dataset_id.split("/")[0]
            if namespace not in list_local_namespaces():
                create_namespace(namespace)
        if final.exists():
            shutil.rmtree(final)
        final.parent.mkdir(parents=True, exist_ok=True)
        (tmp / dataset_id).replace(final)
    finally:
        env.close()
        shutil.rmtree(tmp, ignore_errors=True)
    return MinariExport(
        dataset_id=dataset_id,
        path=final,
        episodes=len(buffers),
        steps=ds.num_units,
        checksum=ds.checksum(),
    )


def load_minari(dataset_id: str, root: str | os.PathLike[str]) -> Any:
    """``minari.load_dataset(dataset_id)`` from the datasets folder ``root``."""
    import minari

    with _datasets_path(Path(root)):
        return minari.load_dataset(dataset_id)


def check_round_trip(ds: OfflineDataset, dataset: Any) -> None:
    """``ValueError`` naming the first array of ``dataset`` (a MinariDataset) that is not ``ds``'s.

    Compares every episode's observations, actions, rewards, terminations, truncations and
    infos, the episode boundaries, the backgrounds and the stated checksum.
    """
    chains = list(episode_units(ds))
    if dataset.total_episodes != len(chains) or dataset.total_steps != ds.num_units:
        raise ValueError(
            f"the Minari dataset has {dataset.total_episodes} episodes and "
            f"{dataset.total_steps} steps, the offline dataset {len(chains)} and {ds.num_units}"
        )
    if dataset.storage.metadata.get("sfdqn_dataset_checksum") != ds.checksum():
        raise ValueError("the Minari dataset names another offline dataset's checksum")
    meta = list(dataset.storage.get_episode_metadata(range(len(chains))))
    for (e, units), episode, info in zip(chains, dataset.iterate_episodes(), meta, strict=True):
        frames = np.r_[ds.obs_index[units[0]], ds.next_obs_index[units]]
        want = {
            "observations.tactile": ds.images[frames][:, None],
            "observations.joints": ds.joints[frames],
            "actions": ds.action[units],
            "rewards": ds.reward[units],
            "terminations": ds.terminated[units],
            "truncations": ds.truncated[units],
            "infos.contact_rate": ds.contact_rates[frames],
            "infos.penetration": ds.penetration[frames],
        }
        got = {
            "observations.tactile": episode.observations["tactile"],
            "observations.joints": episode.observations["joints"],
            "actions": episode.actions,
            "rewards": episode.rewards,
            "terminations": episode.terminations,
            "truncations": episode.truncations,
            "infos.contact_rate": episode.infos["contact_rate"],
            "infos.penetration": episode.infos["penetration"],
        }
        if ds.backgrounds is not None:
            want["background"] = ds.backgrounds[e]
            got["background"] = np.asarray(info.get("background"))
        for name, value in want.items():
            if not np.array_equal(np.asarray(got[name]), value):
                raise ValueError(f"episode {e}: {name} differs from the offline dataset's")
