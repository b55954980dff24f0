"""Can the Q-network's architecture see the contact at all? A supervised probe. Chapter 6.

Not a method of the paper. The learning curves (Sec. V-B) can stay flat for two reasons: the
images do not carry the contact for this network, or the TD signal (the small gaps between the
Q values of the actions) does not single out the good action. The probe trains the same network
with plain labels: the band class (below, in or above the band of Eq. 2) of each state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from sfdqn.experiments import result_json as rj
from sfdqn.experiments.study_configs import BandProbeConfig

if TYPE_CHECKING:
    import torch

    from sfdqn.dataset import OfflineDataset
    from sfdqn.experiments.store import Store

__all__ = ["BandProbeConfig", "BandProbeResult", "band_class_probe", "band_probe_study"]


@dataclass(frozen=True)
class BandProbeResult:
    """What the supervised probe found (:func:`band_class_probe`). Chapter 6.

    Attributes:
        accuracy: Test accuracy of the band class (below, in, above) on D_test's states.
        majority: Share of the most frequent class there: the accuracy of a constant guess.
        steps: Gradient steps trained.
        lr: Adam's learning rate.
    """

    accuracy: float
    majority: float
    steps: int
    lr: float

    SCHEMA = 1
    """The version of :meth:`to_json`'s layout that :meth:`from_json` reads."""

    def to_json(self) -> dict[str, float | int]:
        """The layout of ``band_probe.json`` and ``results.json``'s ``band_probe``."""
        return {
            "accuracy": self.accuracy,
            "majority": self.majority,
            "steps": self.steps,
            "lr": self.lr,
        }

    @classmethod
    def from_json(cls, d: object, where: str = "band probe") -> BandProbeResult:
        """The result from :meth:`to_json`'s layout; ValueError naming a bad field."""
        d = rj.record(d, where)
        rj.check_schema(d, cls.SCHEMA, where)
        return cls(
            accuracy=rj.number(d, "accuracy", where),
            majority=rj.number(d, "majority", where),
            steps=rj.integer(d, "steps", where),
            lr=rj.number(d, "lr", where),
        )


def band_class_probe(
    train_ds: OfflineDataset,
    test_ds: OfflineDataset,
    cfg: BandProbeConfig = BandProbeConfig(),
    *,
    model: str = "shallow",
    seed: int = 0,
) -> dict[str, float | int]:
    """Can the Q-network's architecture see the contact at all? A supervised diagnostic.

    The same network (its first 3 outputs) is trained with cross-entropy to tell from the image
    and joints whether a state is below, in or above the band, on D_train's states; the test
    accuracy on D_test's states says whether the images carry the contact for this network.
    If it does while SFDQN's greedy action stays constant, the difficulty lies in the TD signal
    (the small Q-value gaps between actions), not in perception.

    Returns:
        :class:`BandProbeResult`'s JSON: ``accuracy`` on D_test's states, ``majority`` (the
        share of the most frequent class there: the accuracy of a constant guess), and the
        ``steps`` and ``lr`` used.
    """
    import torch

    from sfdqn.metrics import band_class
    from sfdqn.networks import build_q_net
    from sfdqn.seeding import child_seed

    def xy(ds: OfflineDataset) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        frames = np.unique(ds.obs_index)
        rates = ds.contact_rates[frames]
        labels = band_class(rates)
        return (
            torch.from_numpy(ds.images[frames]),
            torch.from_numpy(ds.joints[frames]),
            torch.from_numpy(labels),
        )

    images, joints, labels = xy(train_ds)
    t_images, t_joints, t_labels = xy(test_ds)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(child_seed(seed, "band-probe"))
        net = build_q_net(model)
    net.set_input_stats(images, joints)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    gen = torch.Generator().manual_seed(child_seed(seed, "band-probe-plan"))
    for _ in range(cfg.steps):
        idx = torch.randint(len(labels), (cfg.batch_size,), generator=gen)
        loss = torch.nn.functional.cross_entropy(net(images[idx], joints[idx])[:, :3], labels[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = net(t_images, t_joints)[:, :3].argmax(dim=1)
    counts = np.bincount(t_labels.numpy(), minlength=3)
    return BandProbeResult(
        accuracy=float((pred == t_labels).float().mean()),
        majority=float(counts.max() / counts.sum()),
        steps=cfg.steps,
        lr=cfg.lr,
    ).to_json()


def band_probe_study(
    cfg: BandProbeConfig, store: Store, train_ds: OfflineDataset, test_ds: OfflineDataset
) -> dict[str, float | int]:
    """:func:`band_class_probe` of the 2-conv network, stored (``band_probe.json``). Chapter 6.

    Keyed by both datasets and ``cfg``: a second call with the same ones reads the file.
    :meth:`BandProbeResult.from_json` types the result.
    """
    from dataclasses import asdict

    from sfdqn.experiments.store import fingerprint

    key = fingerprint(
        {"train": train_ds.checksum(), "test": test_ds.checksum(), "probe": asdict(cfg)}
    )
    return store.cached_json(
        "band_probe.json", key, lambda: band_class_probe(train_ds, test_ds, cfg)
    )
