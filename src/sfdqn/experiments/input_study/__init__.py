r"""Which image should the network read: raw, subtracted or thresholded? Sec. III-A, III-D.

Sec. III-D feeds SFDQN "the preprocessed image"; Sec. III-A's pipeline has three candidates
(:data:`sfdqn.inputs.INPUT_KINDS`): the raw 64x48 grayscale image ``I``, the subtraction image
``|I - B|`` against the stored no-contact image ``B``, and the threshold filter's mask
``255 * (|I - B| > threshold)`` (:func:`sfdqn.inputs.network_input`); two more are choices for a
real sensor, the mask centred on its contact and the mask's area drawn as a disc. This module
trains the first model of the preset (the 2-conv ``shallow`` of Fig. 5, Algorithm 2 with
``cfg.dqn``) on each and asks two questions:

* **simulation** -- the paper precision (Sec. V-B) and the true precision on D_test, of the final
  weights and of the best ones (chosen on D_val), with a 95 % bootstrap interval over seeds
  (:func:`sfdqn.metrics.bootstrap_interval`);
* **real frames** -- the same policies on the 48 real GelSight ball presses shipped by ``taxim``
  (:func:`sfdqn.real_data.real_gelsight`), scored as :mod:`sfdqn.experiments.real_frames` scores
  them: each press judged by the paper's rule from its own ContactRate (Eq. 1, against the real
  no-contact frame), precision and class-balanced precision; the presses go to the trained
  :class:`~sfdqn.policy.SFDQNPolicy` with the real no-contact image as its background, so they
  pass through the policy's own :func:`~sfdqn.inputs.network_input`, and carry the D_train mean
  joints (:func:`sfdqn.experiments.real_frames.mean_joints`).

The backgrounds. The simulator draws each episode's camera at reset and stores its no-contact
image as the background of Eq. 1 (``SurfaceFollowEnv.background_image``); the collection
records it per episode in the dataset (``OfflineDataset.backgrounds``), and each kind is the
network whose config names it (``NetworkConfig.image_input``) trained on
:func:`sfdqn.inputs.dataset_input` of the dataset. :func:`check_backgrounds` checks that every
stored ContactRate is Eq. 1 of its image against its episode's recorded background; the
independent :func:`episode_backgrounds` recovers the backgrounds by collecting Algorithm 1
again (:func:`sfdqn.experiments.ceiling.recollect`), and the tests check that both agree.

``raw`` is the book's input: with the preset's M its runs are the learning-curve runs of
:mod:`sfdqn.experiments.learning_curves` (same data, config, runtime and seeds, so the same
training key, ``runs[kind][i].training_key``), a check of the study.

Run it with ``sfdqn input-study --preset companion [--steps M] [--seeds 0 1 2]``
(:class:`InputStudyConfig`: every flag).

The package: :mod:`~sfdqn.experiments.input_study.config` (files, version, seeds, flags),
:mod:`~sfdqn.experiments.input_study.backgrounds` (the backgrounds of Eq. 1, checked),
:mod:`~sfdqn.experiments.input_study.sensor` (the real presses, where the contacts lie, the
sensors), :mod:`~sfdqn.experiments.input_study.study` (the runs),
:mod:`~sfdqn.experiments.input_study.table` (what the command prints),
:mod:`~sfdqn.experiments.input_study.result` (the typed result) and
:mod:`~sfdqn.experiments.input_study.reading` (the study in words).
"""

from __future__ import annotations

from sfdqn.experiments.input_study.backgrounds import (
    check_backgrounds,
    episode_backgrounds,
    frame_episodes,
    with_network_input,
)
from sfdqn.experiments.input_study.config import (
    BENCHMARK_SETS,
    DEFAULT_SEEDS,
    INPUTS_VERSION,
    SENSORS,
    STUDY_FILE,
    InputStudyConfig,
    study_dqn,
    study_file,
)
from sfdqn.experiments.input_study.reading import (
    INPUT_NAMES,
    contact_location_findings,
    image_only_findings,
    input_findings,
    input_table,
    sensor_findings,
    transfer_findings,
)
from sfdqn.experiments.input_study.result import InputStudyResult, InputSummary
from sfdqn.experiments.input_study.sensor import (
    RealInputs,
    contact_centroids,
    real_inputs,
    sensor_variant,
)
from sfdqn.experiments.input_study.study import input_study, stored_input_study
from sfdqn.experiments.input_study.table import format_table, stored_raw_runs

__all__ = [
    "BENCHMARK_SETS",
    "DEFAULT_SEEDS",
    "INPUTS_VERSION",
    "INPUT_NAMES",
    "SENSORS",
    "STUDY_FILE",
    "InputStudyConfig",
    "InputStudyResult",
    "InputSummary",
    "RealInputs",
    "check_backgrounds",
    "contact_centroids",
    "contact_location_findings",
    "episode_backgrounds",
    "format_table",
    "frame_episodes",
    "image_only_findings",
    "input_findings",
    "input_study",
    "input_table",
    "real_inputs",
    "sensor_findings",
    "sensor_variant",
    "stored_input_study",
    "stored_raw_runs",
    "study_dqn",
    "study_file",
    "transfer_findings",
    "with_network_input",
]
