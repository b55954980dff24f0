"""What the Q-network reads: the raw image, the subtraction image or the thresholded mask.

Sec. III-A turns a GelSight frame into a 64x48 grayscale image, subtracts the stored no-contact
image (the background) and keeps the pixels above a threshold; Eq. 1 counts them. Sec. III-D
feeds "the preprocessed image" to SFDQN without saying which stage of that pipeline it is.
:func:`network_input` gives each reading:

============  ====================================  ==========================================
kind          image                                 pipeline stage (Sec. III-A)
============  ====================================  ==========================================
raw           ``I``                                 grayscale, resized to 64x48
difference    ``|I - B|``                           after background subtraction
mask          ``255 * (|I - B| > threshold)``       after the threshold filter, binarised
centred_mask  the mask, moved to the image centre   the mask, wherever the contact lies
disc          the mask's pixel count, as a disc     the mask's area only: its ContactRate
============  ====================================  ==========================================

``centred_mask`` is not a reading of the paper but a choice for a real sensor: the mask shifted
(by whole pixels, pixels moved past the edge dropped) so that the centroid of its pixels lands
on the image's centre pixel (row 24, column 32), the shift rounded half up in exact integer
arithmetic (:func:`centre_shift`). The paper's rule of proper actions depends on ContactRate
only, which does not depend on where the contact lies; the simulated contacts lie where the flat
board meets the domed gel, while a real press may lie anywhere on the gel (chapter 11 measures
both), and a network that has only seen contacts in one place does not read them elsewhere.

``disc`` goes one step further, for the same reason: it keeps only the mask's pixel count
(Eq. 1's ContactRate times 3.072) and draws that many pixels as a disc on the centre, the pixels
nearest :data:`CENTRE` first (:data:`DISC_RANK`). Two masks of the same area give the same disc,
whatever their shape: the simulated contact is a set of the gel's bright stripes spread over the
contact patch, a real ball press one compact blob (chapter 11), and a network trained on the one
does not read the other. A network on the disc sees ContactRate and the joints, nothing of the
contact's shape or place; that is all the paper's rule of proper actions and its reward (Eq. 2)
read, and less than a network could use to choose between the two joints.

``I`` and ``B`` are uint8 (48, 64) images; the subtraction is exact on integers, as
:func:`sfdqn.contact.subtract_background`; the mask's non-zero pixels are exactly those Eq. 1
counts (:func:`sfdqn.contact.threshold_filter`). Bad input raises a ``TypeError`` (wrong type or
dtype) or a ``ValueError`` (wrong shape, empty, unknown kind, threshold out of range).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from sfdqn.config import ContactConfig
from sfdqn.contact import subtract_background, threshold_filter

if TYPE_CHECKING:
    from sfdqn.dataset import OfflineDataset

__all__ = [
    "CENTRE",
    "DISC_RANK",
    "INPUT_KINDS",
    "INPUT_META_KEY",
    "InputKind",
    "centre_shift",
    "dataset_input",
    "dataset_input_kind",
    "network_datasets",
    "network_input",
]

InputKind = Literal["raw", "difference", "mask", "centred_mask", "disc"]
"""The type of ``NetworkConfig.image_input`` (the command line offers its values as choices)."""

INPUT_KINDS: tuple[str, ...] = get_args(InputKind)
"""The readings of Sec. III-D's "preprocessed image", in pipeline order (Sec. III-A)."""

INPUT_META_KEY: str = "image_input"
"""The entry of a dataset's ``meta`` that names the image its ``images`` hold (absent: raw)."""

_IMAGE_SHAPE: tuple[int, int] = ContactConfig().image_shape


def _check_uint8(x: object, name: str) -> NDArray[np.uint8]:
    if not isinstance(x, np.ndarray):
        raise TypeError(f"{name} must be a numpy.ndarray, got {type(x).__name__}")
    if x.dtype != np.uint8:
        raise TypeError(
            f"{name} must have dtype uint8 (8-bit grey levels, Sec. III-A), got {x.dtype}"
        )
    if x.size == 0:
        raise ValueError(f"{name} is empty (shape {x.shape})")
    return x


def network_input(
    images: NDArray[np.uint8],
    background: NDArray[np.uint8],
    kind: str,
    threshold: int,
) -> NDArray[np.uint8]:
    """The image the network reads, for one reading of Sec. III-D's "preprocessed image".

    Args:
        images: Preprocessed 64x48 images (Sec. III-A), shape (48, 64) or (n, 48, 64), uint8.
        background: The stored no-contact image of Sec. III-A: one (48, 64) image for all
            ``images``, or one per image, of the same shape as ``images``. Unused by ``raw``
            but checked all the same.
        kind: One of :data:`INPUT_KINDS`: ``raw`` (the image itself), ``difference`` (the
            subtraction image ``|I - B|``), ``mask`` (255 where ``|I - B| > threshold``, else
            0: the threshold filter of Sec. III-A, binarised), ``centred_mask`` (the mask
            moved so its centroid lies on the centre pixel: :func:`centre_shift`) or ``disc``
            (as many pixels as the mask, the nearest to the centre: :data:`DISC_RANK`).
        threshold: The threshold filter's grey levels, an integer in [0, 255) (the ContactRate
            threshold of Eq. 1, ``ContactConfig.threshold``). Unused by ``raw`` and
            ``difference`` but checked all the same.

    Returns:
        uint8 images of the shape of ``images`` (a new array; ``raw`` returns a copy).

    Raises:
        TypeError: ``images`` or ``background`` not a uint8 NumPy array, ``kind`` not a
            string, ``threshold`` not an integer.
        ValueError: An empty array, a shape other than the above, an unknown ``kind`` or a
            ``threshold`` outside [0, 255).
    """
    if not isinstance(kind, str):
        raise TypeError(f"kind must be a string, one of {INPUT_KINDS}, got {kind!r}")
    if kind not in INPUT_KINDS:
        raise ValueError(f"unknown network input {kind!r}: choose one of {INPUT_KINDS}")
    if isinstance(threshold, bool) or not isinstance(threshold, int | np.integer):
        raise TypeError(f"threshold must be an integer number of grey levels, got {threshold!r}")
    if not 0 <= threshold < 255:
        raise ValueError(f"threshold must be in [0, 255), got {threshold}")
    images = _check_uint8(images, "images")
    background = _check_uint8(background, "background")
    if images.ndim not in (2, 3) or images.shape[-2:] != _IMAGE_SHAPE:
        raise ValueError(
            f"images must have shape {_IMAGE_SHAPE} (the 64x48 image of Sec. III-A, rows x "
            f"cols) or (n, {_IMAGE_SHAPE[0]}, {_IMAGE_SHAPE[1]}), got {images.shape}"
        )
    if background.shape != _IMAGE_SHAPE and background.shape != images.shape:
        raise ValueError(
            f"background must be one image of shape {_IMAGE_SHAPE} or one per image, of the "
            f"images' shape {images.shape}; got {background.shape}"
        )
    if kind == "raw":
        return images.copy()
    if background.shape == _IMAGE_SHAPE:
        diff = subtract_background(images, background)
    else:  # one background per image: the same integer arithmetic, image by image
        diff = np.abs(images.astype(np.int16) - background.astype(np.int16)).astype(np.uint8)
    if kind == "difference":
        return diff
    mask = np.where(threshold_filter(diff, int(threshold)) > 0, 255, 0).astype(np.uint8)
    if kind == "mask":
        return mask
    if kind == "disc":
        counts = np.count_nonzero(mask, axis=(-2, -1))
        return np.where(DISC_RANK < np.asarray(counts)[..., None, None], 255, 0).astype(np.uint8)
    if mask.ndim == 2:
        return _centred(mask)
    return np.stack([_centred(m) for m in mask])


CENTRE: tuple[int, int] = (_IMAGE_SHAPE[0] // 2, _IMAGE_SHAPE[1] // 2)
"""The pixel (row, column) the centred mask's centroid lands on: (24, 32)."""


def _disc_rank() -> NDArray[np.int64]:
    rows, cols = np.indices(_IMAGE_SHAPE)
    dist2 = (rows - CENTRE[0]) ** 2 + (cols - CENTRE[1]) ** 2
    order = np.argsort(dist2.ravel(), kind="stable")  # ties: row by row, left to right
    rank = np.empty(order.size, dtype=np.int64)
    rank[order] = np.arange(order.size)
    return rank.reshape(_IMAGE_SHAPE)


DISC_RANK: NDArray[np.int64] = _disc_rank()
"""(48, 64): each pixel's place in the order of squared distance to :data:`CENTRE` (ties row by
row, left to right). The ``disc`` of a mask with n pixels is the n pixels of rank below n."""
DISC_RANK.flags.writeable = False


def centre_shift(mask: NDArray[np.uint8]) -> tuple[int, int]:
    """The whole-pixel shift (rows, columns) that moves ``mask``'s centroid onto :data:`CENTRE`.

    For the n non-zero pixels with coordinate sums ``S_r`` and ``S_c``, the row shift is
    ``round(CENTRE_r - S_r / n)``, rounded half up, computed exactly in integers as
    ``floor((2 CENTRE_r n - 2 S_r + n) / (2 n))`` (the columns alike); ``(0, 0)`` for an empty
    mask.
    """
    rows, cols = np.nonzero(mask)
    n = len(rows)
    if n == 0:
        return (0, 0)
    sr, sc = int(rows.sum()), int(cols.sum())
    return (
        (2 * CENTRE[0] * n - 2 * sr + n) // (2 * n),
        (2 * CENTRE[1] * n - 2 * sc + n) // (2 * n),
    )


def _centred(mask: NDArray[np.uint8]) -> NDArray[np.uint8]:
    dr, dc = centre_shift(mask)
    rows, cols = np.nonzero(mask)
    rows, cols = rows + dr, cols + dc
    keep = (rows >= 0) & (rows < mask.shape[0]) & (cols >= 0) & (cols < mask.shape[1])
    out = np.zeros_like(mask)
    out[rows[keep], cols[keep]] = 255
    return out


def dataset_input_kind(ds: OfflineDataset) -> str:
    """The image that ``ds.images`` hold: ``ds.meta["image_input"]``, ``raw`` when absent."""
    kind = ds.meta.get(INPUT_META_KEY, "raw")
    if kind not in INPUT_KINDS:
        raise ValueError(f"the dataset's meta names an unknown image input {kind!r}")
    return str(kind)


def dataset_input(ds: OfflineDataset, kind: str, threshold: int) -> OfflineDataset:
    """``ds`` with every image replaced by :func:`network_input` against its episode's background.

    The backgrounds are the dataset's own (``ds.backgrounds``, one per episode, recorded by the
    collection). The result's ``meta["image_input"]`` names ``kind`` (:data:`INPUT_META_KEY`),
    so that :func:`sfdqn.dqn.train` can refuse a dataset that does not hold the images its
    network reads. A dataset that holds ``kind`` already (``raw``: every untransformed one) is
    returned itself.

    Args:
        ds: A dataset of raw images (no ``image_input`` entry), with backgrounds.
        kind: One of :data:`INPUT_KINDS`.
        threshold: The threshold filter's grey levels (``ContactConfig.threshold``).

    Raises:
        ValueError: ``ds`` holds images of another transformed kind, or has no backgrounds (a
            hand-built dataset), or ``kind`` or ``threshold`` is not valid.
    """
    from dataclasses import replace

    if kind not in INPUT_KINDS:
        raise ValueError(f"unknown network input {kind!r}: choose one of {INPUT_KINDS}")
    held = dataset_input_kind(ds)
    if held == kind:
        return ds
    if held != "raw":
        raise ValueError(f"the dataset holds {held!r} images, not raw ones to make {kind!r} of")
    images = network_input(ds.images, ds.frame_backgrounds(), kind, threshold)
    return replace(ds, images=images, meta={**ds.meta, INPUT_META_KEY: kind})


def network_datasets(
    kind: str, threshold: int, *datasets: OfflineDataset
) -> tuple[OfflineDataset, ...]:
    """``datasets`` as a network that reads ``kind`` images reads them (``image_input``).

    :func:`dataset_input` of each, against each episode's background, at ``threshold`` (the
    threshold of Eq. 1, ``ContactConfig.threshold``); raw images (the default kind) and
    datasets that hold ``kind`` already are returned as they are.
    """
    return tuple(dataset_input(ds, kind, threshold) for ds in datasets)
