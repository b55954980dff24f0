"""The backgrounds of Eq. 1 of each episode, checked, and a dataset through a network input.

:func:`check_backgrounds` checks that every stored ContactRate is Eq. 1 of its image against its
episode's recorded background; the independent :func:`episode_backgrounds` recovers the
backgrounds by collecting Algorithm 1 again (:func:`sfdqn.experiments.ceiling.recollect`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset
    from sfdqn.presets import ReproduceConfig

__all__ = ["check_backgrounds", "episode_backgrounds", "frame_episodes", "with_network_input"]


def frame_episodes(ds: OfflineDataset) -> NDArray[np.int64]:
    """The episode id of each frame of ``ds``, (F,): :meth:`OfflineDataset.frame_episodes`."""
    return ds.frame_episodes()


def episode_backgrounds(
    cfg: ReproduceConfig, ds: OfflineDataset, *, progress: bool = False
) -> NDArray[np.uint8]:
    """The background of Eq. 1 of each episode of ``ds``, (E, 48, 64) uint8, by episode id.

    Collects Algorithm 1 again (:func:`sfdqn.experiments.ceiling.recollect`: the dataset's seed
    and size, ``cfg.env``, the probes off) with an ``on_frame`` hook that keeps the
    environment's stored no-contact image (``env.get_state().world.camera.background``) of every
    frame. Then checks that

    * the new collection equals ``ds`` in every array but the probes, byte for byte;
    * each episode's frames share one background and no two episodes share one (each reset
      draws a new camera);
    * every stored ContactRate is Eq. 1 (:func:`sfdqn.contact.contact_rate`) of its stored image
      against its episode's background, exactly (as float32, as stored);
    * where ``ds`` recorded backgrounds (``ds.backgrounds``), they are these.

    Raises:
        ValueError: ``ds`` was not collected with the default collection settings, or its
            episode ids are not 0..E-1.
        RuntimeError: One of the checks above fails.
    """
    from sfdqn.contact import contact_rate
    from sfdqn.experiments.ceiling import recollect

    num_episodes = int(ds.episode.max()) + 1
    if not np.array_equal(np.unique(ds.episode), np.arange(num_episodes)):
        raise ValueError("the dataset's episode ids are not 0..E-1")
    seen: list[Any] = []  # the distinct Background objects, in the order the frames met them
    which = np.full(ds.num_frames, -1, dtype=np.int64)

    def keep(frame: int, env: Any) -> None:
        background = env.get_state().world.camera.background
        if not seen or seen[-1] is not background:
            seen.append(background)
        if 0 <= frame < len(which):
            which[frame] = len(seen) - 1

    recollect(cfg, ds, keep, progress=progress)  # checks the arrays against ds's
    if np.any(which < 0):
        raise RuntimeError("some frames were not re-collected")
    episode_of = frame_episodes(ds)
    pick = np.full(num_episodes, -1, dtype=np.int64)
    pick[episode_of] = which
    if not np.array_equal(pick[episode_of], which):
        raise RuntimeError("the frames of one episode were recorded under different backgrounds")
    if len(np.unique(pick)) != num_episodes:
        raise RuntimeError("two episodes were recorded under the same background")
    backgrounds = np.stack([seen[int(k)].image for k in pick]).astype(np.uint8)
    for e in range(num_episodes):
        frames = np.flatnonzero(episode_of == e)
        rates = np.asarray(
            contact_rate(ds.images[frames], backgrounds[e], cfg.env.contact), dtype=np.float64
        )
        if not np.array_equal(rates.astype(np.float32), ds.contact_rates[frames]):
            raise RuntimeError(
                f"episode {e}: ContactRate (Eq. 1) of the stored images against the recovered "
                "background differs from the stored ContactRate"
            )
    if ds.backgrounds is not None and not np.array_equal(ds.backgrounds, backgrounds):
        raise RuntimeError("the backgrounds the dataset recorded differ from the re-collected ones")
    backgrounds.setflags(write=False)
    return backgrounds


def check_backgrounds(cfg: ReproduceConfig, ds: OfflineDataset) -> None:
    """Every stored ContactRate of ``ds`` is Eq. 1 of its image against its episode's background.

    Exactly, as float32 (as stored), at ``cfg.env.contact``'s threshold.

    Raises:
        ValueError: ``ds`` has no backgrounds.
        RuntimeError: A ContactRate differs; the message names the first episode.
    """
    from sfdqn.contact import contact_rate

    if ds.backgrounds is None:
        raise ValueError("the dataset has no backgrounds: collect it with sfdqn.behaviour.collect")
    episode_of = ds.frame_episodes()
    for e in np.unique(episode_of):
        frames = np.flatnonzero(episode_of == e)
        rates = np.asarray(
            contact_rate(ds.images[frames], ds.backgrounds[e], cfg.env.contact),
            dtype=np.float64,
        )
        if not np.array_equal(rates.astype(np.float32), ds.contact_rates[frames]):
            raise RuntimeError(
                f"episode {int(e)}: ContactRate (Eq. 1) of the stored images against the "
                "recorded background differs from the stored ContactRate"
            )


def with_network_input(
    ds: OfflineDataset, backgrounds: NDArray[np.uint8], kind: str, threshold: int
) -> OfflineDataset:
    """``ds`` with each image replaced by :func:`~sfdqn.inputs.network_input` of its episode.

    Args:
        ds: A dataset or a subset of one (a subset keeps the episode ids of its units).
        backgrounds: (E, 48, 64) uint8, the background of each episode id
            (:func:`episode_backgrounds`).
        kind: One of :data:`~sfdqn.inputs.INPUT_KINDS`.
        threshold: The threshold filter's grey levels (``ContactConfig.threshold``).

    Returns:
        A new dataset: the same arrays, but ``images``; these ``backgrounds``; the meta names
        ``kind`` (:func:`sfdqn.inputs.dataset_input`).
    """
    from sfdqn.dataset import OfflineDataset
    from sfdqn.inputs import dataset_input

    if not isinstance(backgrounds, np.ndarray) or backgrounds.ndim != 3:
        raise ValueError("backgrounds must be an (E, 48, 64) array, one image per episode")
    episode_of = frame_episodes(ds)
    if int(episode_of.max()) >= len(backgrounds):
        raise ValueError(
            f"the dataset has episode {int(episode_of.max())}, backgrounds only "
            f"{len(backgrounds)} episodes"
        )
    with_backgrounds = OfflineDataset(**ds.arrays(), meta=dict(ds.meta), backgrounds=backgrounds)
    return dataset_input(with_backgrounds, kind, threshold)
