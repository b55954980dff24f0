r"""The trained policies on real GelSight frames: precision of Sec. V-B off the simulator.

The companion trains SFDQN on a simulated sensor; the paper's user runs it on a real one
(Sec. V-C). ``taxim`` ships a real no-contact frame and 48 real ball presses of a GelSight gel
(:func:`sfdqn.real_data.real_gelsight`). This module scores a policy's greedy actions on those
frames with the paper's rule for a "proper" action (Sec. V-B,
:func:`sfdqn.metrics.paper_good_actions`): below the band [cr_min, cr_max] of Eq. 2 the good
actions are A_ic, inside it A_uc, above it A_dc (Algorithm 1's subsets), each state judged by its
*own* ContactRate (Eq. 1, measured on the real frame against the real background, Sec. III-A).

Three sets of states, one table (:func:`real_frame_benchmark`):

* **real** -- the 48 real presses. Their ContactRate is 16-42 (chapter 1): almost all inside the
  band, a few below, so precision on them mostly measures "stay still when in the band".
* **semi-real** -- each press scaled toward and away from the real background,
  :math:`B + \alpha (I - B)` on the raw BGR frame (:func:`scale_toward_background`), for
  :math:`\alpha` in ``RealBenchmarkConfig.alphas``. ContactRate then spans below, in and above the
  band while every pixel keeps the real sensor's texture, vignetting and camera noise (the
  background's own noise exactly, the press's noise scaled by alpha). It is **not** a model of a
  lighter or deeper press: it does not model the gel's deformation shape (a deeper ball press
  grows the contact disc; scaling only changes the contrast of the same disc), shear, the
  change of shading with indentation depth, lighting changes or saturation other than the clip
  to [0, 255]. alpha = 1 is the real frame byte for byte and alpha = 0 the background.
* **simulated** -- the same policy on simulated D_test states matched to the semi-real set by
  ContactRate: for each semi-real frame, the distinct D_test state with the nearest ContactRate
  (:func:`nearest_rate_indices`; ties to the lowest frame index, so a state may be used more than
  once). Matching one state per frame, rather than re-weighting ContactRate bins, gives the
  simulated set the same ContactRate distribution (and so the same class weights, up to a
  match landing across a band edge) as the semi-real one, with its own images and joints; the
  largest rate gap of the match is reported. ``simulated-real`` matches the 48 real presses
  instead, and ``simulated-mean-joints`` is the ``simulated`` set with its joints replaced by
  the D_train mean (see below), which separates the image from the joints.

The real presses come without joint readings. Every real and semi-real state is given the mean
joint vector of D_train's frames (:func:`mean_joints`; the statistics the network centres its
joint input with come from the same frames, less D_val), and each row of the table says which
joints it used. :func:`joint_agreement` measures how much the greedy action on the real frames
depends on that choice.

Scores (:func:`score_actions`): the precision of Sec. V-B, the precision in each
ContactRate class (below / in / above the band; NaN for an empty class), the class-balanced
precision (the mean of the non-empty classes' precisions), class counts and the chosen-action
histogram. The references (:func:`reference_scores`) are a uniformly random policy (its exact
expectation, :math:`\frac{1}{n}\sum_i |G(s_i)| / 9`, per class likewise), every constant
action, and the strongest simple rule that reads what a contact-area input carries: the
ContactRate rule (:func:`contact_rate_rule`), which scores 1 by construction because each state
is judged by its own ContactRate. A policy whose input carries ContactRate (the mask, the disc)
is read against that bound, not only against random or a constant.
"""

from __future__ import annotations

from sfdqn.experiments.real_frames.benchmark import (
    JOINT_OFFSETS,
    RealBenchmarkConfig,
    RealFrameBenchmark,
    joint_agreement,
    joint_sensitivity,
    real_frame_benchmark,
)
from sfdqn.experiments.real_frames.reading import (
    real_frame_answer,
    real_frame_findings,
    real_frame_table,
    real_reference_table,
)
from sfdqn.experiments.real_frames.result import (
    RealFrameResult,
    RealReferences,
    RealSummaryRow,
    ReferenceScore,
)
from sfdqn.experiments.real_frames.scores import (
    CONTACT_RATE_RULE,
    DEFAULT_ALPHAS,
    MEAN_JOINTS,
    OWN_JOINTS,
    SETS,
    Scores,
    constant_scores,
    contact_rate_rule,
    random_scores,
    reference_scores,
    score_actions,
)
from sfdqn.experiments.real_frames.sets import (
    FrameSet,
    matched_set,
    mean_joints,
    nearest_rate_indices,
    real_set,
    scale_toward_background,
    semi_real_set,
    subsets_of,
)
from sfdqn.experiments.real_frames.study import (
    REAL_FRAMES_VERSION,
    STUDY_SETS,
    real_frame_study,
)

__all__ = [
    "CONTACT_RATE_RULE",
    "DEFAULT_ALPHAS",
    "JOINT_OFFSETS",
    "MEAN_JOINTS",
    "OWN_JOINTS",
    "REAL_FRAMES_VERSION",
    "SETS",
    "STUDY_SETS",
    "FrameSet",
    "RealBenchmarkConfig",
    "RealFrameBenchmark",
    "RealFrameResult",
    "RealReferences",
    "RealSummaryRow",
    "ReferenceScore",
    "Scores",
    "constant_scores",
    "contact_rate_rule",
    "joint_agreement",
    "joint_sensitivity",
    "matched_set",
    "mean_joints",
    "nearest_rate_indices",
    "random_scores",
    "real_frame_answer",
    "real_frame_benchmark",
    "real_frame_findings",
    "real_frame_study",
    "real_frame_table",
    "real_reference_table",
    "real_set",
    "reference_scores",
    "scale_toward_background",
    "score_actions",
    "semi_real_set",
    "subsets_of",
]
