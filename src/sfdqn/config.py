"""Frozen configuration dataclasses, one per stage of the paper's pipeline.

Every field that comes from the paper names its place (section, equation, algorithm). Every
field the paper does not give is marked ``assumption`` with the reason; the book's deviations
chapter lists them all.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ContactConfig:
    """The GelSight image pipeline and ContactRate (Sec. III-A, Eq. 1). Chapter 1.

    Attributes:
        frame_height: Rows of a raw GelSight frame, px. Sec. III-A: the sensor outputs 640x480.
        frame_width: Columns of a raw GelSight frame, px. Sec. III-A.
        image_height: Rows after resizing, px. Sec. III-A: "64x48" is width x height, so the
            NumPy shape of the image SFDQN sees is (48, 64).
        image_width: Columns after resizing, px. Sec. III-A.
        threshold: Threshold filter on the background-subtracted 64x48 grayscale image, in grey
            levels (0-255); a pixel counts as changed when ``|image - background| > threshold``.
            Assumption: the paper uses "a threshold filter to remove noisy pixels" without a
            value. 10 is chosen from the 48 real GelSight ball presses shipped by ``taxim``: it
            is the smallest threshold that leaves (almost) no changed pixel away from the
            contact, and it puts the median real press near the middle of the paper's band
            (chapter 1 shows the sweep; ``tests/test_contact.py`` checks it on the real frames).
        scale: ContactRate units per unit fraction of changed pixels. Eq. 1: "x 1000" (per
            mille).
    """

    frame_height: int = 480
    frame_width: int = 640
    image_height: int = 48
    image_width: int = 64
    threshold: int = 10
    scale: float = 1000.0

    @property
    def frame_shape(self) -> tuple[int, int, int]:
        """NumPy shape of a raw BGR frame, (rows, cols, channels)."""
        return (self.frame_height, self.frame_width, 3)

    @property
    def image_shape(self) -> tuple[int, int]:
        """NumPy shape of the preprocessed grayscale image, (rows, cols)."""
        return (self.image_height, self.image_width)

    def __post_init__(self) -> None:
        for name in ("frame_height", "frame_width", "image_height", "image_width"):
            if getattr(self, name) <= 0:
                value = getattr(self, name)
                raise ValueError(f"ContactConfig.{name} must be positive, got {value}")
        if not 0 <= self.threshold < 255:
            raise ValueError(f"ContactConfig.threshold must be in [0, 255), got {self.threshold}")
        if self.scale <= 0:
            raise ValueError(f"ContactConfig.scale must be positive, got {self.scale}")


@dataclass(frozen=True)
class RewardConfig:
    """The reward of Eq. 2 and its desired ContactRate band (Sec. III-B, IV-C). Chapter 2.

    Attributes:
        cr_min: Lower end of the desired ContactRate band, inclusive. Sec. IV-C: 20.
        cr_max: Upper end of the desired ContactRate band, inclusive. Sec. IV-C: 40.
        reward_in_band: Reward when ContactRate of s' is in [cr_min, cr_max]. Eq. 2: 10.
        reward_outside: Reward otherwise. Eq. 2: 0.
    """

    cr_min: float = 20.0
    cr_max: float = 40.0
    reward_in_band: float = 10.0
    reward_outside: float = 0.0

    @property
    def cr_ideal(self) -> float:
        """The band's median, ``(cr_min + cr_max) / 2`` (Algorithm 1, line 3)."""
        return (self.cr_min + self.cr_max) / 2.0

    def __post_init__(self) -> None:
        if not self.cr_min <= self.cr_max:
            raise ValueError(
                f"RewardConfig needs cr_min <= cr_max, got cr_min={self.cr_min}, "
                f"cr_max={self.cr_max}"
            )


@dataclass(frozen=True)
class ThresholdSelection:
    """How chapter 1 chooses ``ContactConfig.threshold`` from real GelSight presses.

    The paper gives no threshold (Sec. III-A). The rule: the smallest threshold at which the
    pixels *away from* every real contact count for at most ``max_false_rate`` ContactRate.

    Attributes:
        max_false_rate: Largest ContactRate (per mille) that noise and illumination drift away
            from the contact may produce. Assumption: ``cr_min / 10`` = 2, so noise alone can
            never move a state a tenth of the way into the paper's band (Sec. IV-C).
        exclusion_factor: Pixels within ``exclusion_factor x touch_radius`` of a press centre
            count as contact, not noise. Assumption: 1.6, because the real presses light up a
            ring of shading around the labelled contact radius.
    """

    max_false_rate: float = 2.0
    exclusion_factor: float = 1.6
