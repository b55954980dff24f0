"""Probe the package as a demanding user would: bad inputs and damaged files, counted.

Not collected by pytest (the name does not match ``test_*.py``). Run it from the checkout::

    .venv/bin/python tests/probe_robustness.py           # every class, the results store too
    .venv/bin/python tests/probe_robustness.py --quick   # without the store (no subprocesses)

Each case ends in one of four verdicts:

* ``clear``: refused with a ``ValueError``, ``TypeError``, ``FileNotFoundError`` or (a diverging
  training run) ``FloatingPointError`` naming the problem (the CLI: exit status 2 and one line
  on stderr); for the results store, the damaged file recomputed with one line saying so and the
  same results; for the environment, a failed reset that changed nothing;
* ``unchanged``: a damaged file that still loads with exactly the original content (a flipped
  byte in a part of the zip that holds no data); no harm done;
* ``silent``: nonsense accepted, or a damaged file used as if it were intact;
* ``crash``: any other exception, or a traceback from the command.

It prints a table per class and the total; the goal is 0 silent and 0 crash.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import traceback
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from test_store_heals import swap_action_subsets  # this folder is on the path of a script

CLEAR_ERRORS = (ValueError, TypeError, FileNotFoundError, FloatingPointError)
RESULTS: dict[str, list[tuple[str, str, str]]] = defaultdict(list)


def case(group: str, name: str, fn: Callable[[], str | None]) -> None:
    """Run one case; ``fn`` returns ``"unchanged"`` for a harmless load, else None (silent)."""
    try:
        out = fn()
    except CLEAR_ERRORS as exc:
        verdict, note = "clear", str(exc).splitlines()[0][:110] if str(exc) else type(exc).__name__
    except Exception as exc:  # anything else is a crash
        verdict, note = "crash", f"{type(exc).__name__}: {exc}"[:110]
    else:
        verdict, note = (out or "silent"), ""
    RESULTS[group].append((name, verdict, note))


def flip(path: Path, at: int, mask: int = 0xFF) -> None:
    raw = bytearray(path.read_bytes())
    raw[at] ^= mask
    path.write_bytes(bytes(raw))


def same_state(a: dict, b: dict) -> bool:
    return set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)


# ----------------------------------------------------------------------------- the classes
def probe_policies(tmp: Path) -> None:
    from sfdqn.fileio import with_digest
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import POLICY_FORMAT, SFDQNPolicy

    torch.manual_seed(0)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    original = policy.q_net.state_dict()
    good = tmp / "good.policy.pt"
    policy.save(good)
    size = good.stat().st_size

    def load_as(path: Path) -> Callable[[], str | None]:
        def fn() -> str | None:
            loaded = SFDQNPolicy.load(path).q_net.state_dict()
            return "unchanged" if same_state(loaded, original) else None

        return fn

    for i in range(11):  # spread byte flips
        path = tmp / f"spread{i}.policy.pt"
        shutil.copy(good, path)
        flip(path, int(size * (i + 0.5) / 11))
        case("policy files", f"byte flip at {(i + 0.5) / 11:.0%}", load_as(path))
    raw = good.read_bytes()
    for name in list(original)[:7]:  # targeted: the sign bit of a tensor's first element
        path = tmp / f"target-{name}.policy.pt"
        shutil.copy(good, path)
        at = raw.find(original[name].numpy().tobytes())
        flip(path, at + original[name].element_size() - 1, 0x80)
        case("policy files", f"sign bit of {name}", load_as(path))
    for share in (0.0, 0.1, 0.5, 0.9, 0.999):
        path = tmp / f"cut{share}.policy.pt"
        path.write_bytes(raw[: int(len(raw) * share)])
        case("policy files", f"truncated to {share:.1%}", load_as(path))
    state = {k: v.clone() for k, v in original.items()}
    state["head.2.bias"][0] = float("nan")
    network = dataclasses.asdict(policy.q_net.cfg)
    for label, obj in (
        (
            "NaN weights",
            {"format": POLICY_FORMAT, "network": network, "contact": {}, "state_dict": state},
        ),
        (
            "unknown model",
            {
                "format": POLICY_FORMAT,
                "network": {**network, "model": "x"},
                "contact": {},
                "state_dict": state,
            },
        ),
        (
            "older format",
            {"format": "sfdqn-policy-1", "network": network, "state_dict": original},
        ),
    ):
        path = tmp / f"{label}.policy.pt"
        torch.save(with_digest(obj) if label != "older format" else obj, path)
        case("policy files", label, load_as(path))


def probe_policy_names(tmp: Path) -> None:
    """A valid policy file of one run stored under another run's name: each case a copy."""
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import PolicyRun, SFDQNPolicy

    def stamped(name: str, weights: str, seed: int, model: str = "shallow") -> SFDQNPolicy:
        torch.manual_seed(seed)
        run = PolicyRun(name=name, weights=weights, seed=seed, key=f"key-{name}")  # type: ignore[arg-type]
        net = build_q_net(NetworkConfig(model=model, image_input="raw"))  # type: ignore[arg-type]
        return SFDQNPolicy(net, run=run)

    made = {
        "shallow-per_unit-s0.policy.pt": stamped("shallow-per_unit-s0", "final", 0),
        "shallow-per_unit-s1.policy.pt": stamped("shallow-per_unit-s1", "final", 1),
        "shallow-per_unit-s0.best.policy.pt": stamped("shallow-per_unit-s0", "best", 0),
        "deep-per_unit-s0.policy.pt": stamped("deep-per_unit-s0", "final", 0, "deep"),
    }
    for copied, over, label in (
        ("shallow-per_unit-s1.policy.pt", "shallow-per_unit-s0.policy.pt", "seed 1 over seed 0"),
        ("shallow-per_unit-s0.policy.pt", "shallow-per_unit-s1.policy.pt", "seed 0 over seed 1"),
        ("deep-per_unit-s0.policy.pt", "shallow-per_unit-s0.policy.pt", "a deep over a shallow"),
        ("shallow-per_unit-s0.policy.pt", "shallow-per_unit-s0.best.policy.pt", "final over best"),
        ("shallow-per_unit-s0.best.policy.pt", "shallow-per_unit-s0.policy.pt", "best over final"),
    ):
        folder = tmp / label.replace(" ", "-")
        folder.mkdir()
        made[copied].save(folder / copied)
        shutil.copy(folder / copied, folder / over)
        case("policy names", label, lambda path=folder / over: SFDQNPolicy.load(path) and None)
    run = PolicyRun("shallow-per_unit-s0", "final", 0, "key-another-config")
    kept = tmp / "kept.pt"
    made["shallow-per_unit-s0.policy.pt"].save(kept)
    case(
        "policy names",
        "another key than expected",
        lambda: SFDQNPolicy.load(kept, run=run) and None,
    )


def probe_checkpoints(tmp: Path) -> None:
    from sfdqn.checkpoint import load_checkpoint, save_checkpoint
    from sfdqn.dataset import synthetic_dataset
    from sfdqn.dqn import DQNConfig, train

    ds = synthetic_dataset(300, np.random.default_rng(0))
    train_ds, test_ds = ds.split(0.25, np.random.default_rng(1), block_units=25)
    good = tmp / "run.ckpt.pt"
    train(train_ds, test_ds, DQNConfig.smoke(num_steps=20), seed=0, progress=False,
          checkpoint_path=good)  # fmt: skip
    ckpt = load_checkpoint(good)
    raw = good.read_bytes()

    def load_as(path: Path) -> Callable[[], str | None]:
        def fn() -> str | None:
            again = load_checkpoint(path)
            same = same_state(again["learner"]["q_net"], ckpt["learner"]["q_net"])
            return "unchanged" if same else None

        return fn

    for name in ("head.2.bias", "head.0.weight", "image_branch.0.weight"):
        tensor = ckpt["learner"]["q_net"][name]
        path = tmp / f"flip-{name}.ckpt.pt"
        shutil.copy(good, path)
        flip(path, raw.find(tensor.numpy().tobytes()) + 3, 0x80)
        case("checkpoints", f"sign bit of q_net {name}", load_as(path))
    path = tmp / "cut.ckpt.pt"
    path.write_bytes(raw[: len(raw) // 2])
    case("checkpoints", "truncated", load_as(path))
    path = tmp / "keys.ckpt.pt"
    save_checkpoint({"fingerprint": "x", "learner": {}}, path)
    case("checkpoints", "right tag, missing entries", load_as(path))
    body = {k: v for k, v in ckpt.items() if k not in ("format", "checksum")}
    body["learner"] = {**body["learner"], "q_net": dict(body["learner"]["q_net"])}
    body["learner"]["q_net"]["head.2.bias"] = torch.full_like(
        body["learner"]["q_net"]["head.2.bias"], float("nan")
    )
    path = tmp / "nan.ckpt.pt"
    save_checkpoint(body, path)
    case("checkpoints", "NaN weights", load_as(path))

    def resume_flipped() -> str | None:
        path = tmp / "resume.ckpt.pt"
        shutil.copy(tmp / "flip-head.2.bias.ckpt.pt", path)
        train(train_ds, test_ds, DQNConfig.smoke(num_steps=20), seed=0, progress=False,
              checkpoint_path=path)  # fmt: skip
        return None

    case("checkpoints", "resume from a flipped checkpoint", resume_flipped)


def probe_records(tmp: Path) -> None:
    from sfdqn.dataset import synthetic_dataset
    from sfdqn.dqn import DQNConfig, train
    from sfdqn.experiments.store import Store, read_record, save_record

    ds = synthetic_dataset(300, np.random.default_rng(0))
    train_ds, test_ds = ds.split(0.25, np.random.default_rng(1), block_units=25)
    history = train(train_ds, test_ds, DQNConfig.smoke(num_steps=20), seed=0, progress=False)
    store = Store(tmp / "records")
    save_record(store, "run", history, "key")
    good = store.path("run.npz")
    curves, _ = read_record(good)

    def read_as(path: Path) -> Callable[[], str | None]:
        def fn() -> str | None:
            again, _ = read_record(path)
            same = all(np.array_equal(again[k], curves[k], equal_nan=True) for k in curves)
            return "unchanged" if same else None

        return fn

    raw = good.read_bytes()
    path = tmp / "cut.npz"
    path.write_bytes(raw[:-300])
    case("training records", "truncated", read_as(path))
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    changed = {**arrays, "precision": arrays["precision"] + 0.125}
    path = tmp / "changed.npz"
    np.savez(path, **changed)
    case("training records", "curve rewritten in a consistent zip", read_as(path))
    older = {k: v for k, v in arrays.items() if k not in ("__checksum__", "__format_version__")}
    path = tmp / "older.npz"
    np.savez(path, **older)
    case("training records", "older format", read_as(path))
    for share in (0.3, 0.6, 0.9):
        path = tmp / f"flip{share}.npz"
        path.write_bytes(raw)
        flip(path, int(len(raw) * share))
        case("training records", f"byte flip at {share:.0%}", read_as(path))


def probe_datasets(tmp: Path) -> None:
    from sfdqn.dataset import OfflineDataset, synthetic_dataset

    ds = synthetic_dataset(300, np.random.default_rng(0))
    good = tmp / "d.npz"
    ds.save(good)
    raw = good.read_bytes()

    def load_as(path: Path) -> Callable[[], str | None]:
        def fn() -> str | None:
            again = OfflineDataset.load(path)
            same = again.checksum() == ds.checksum() and again.meta == ds.meta
            return "unchanged" if same else None

        return fn

    for share in (0.0, 0.3, 0.6, 0.9):
        path = tmp / f"flip{share}.npz"
        path.write_bytes(raw)
        flip(path, int(len(raw) * share))
        case("datasets", f"byte flip at {share:.0%}", load_as(path))
    path = tmp / "cut.npz"
    path.write_bytes(raw[: len(raw) // 2])
    case("datasets", "truncated", load_as(path))
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(arrays["__meta__"].tobytes())
    meta["action_subsets"]["increase"] = [0]
    path = tmp / "meta.npz"
    np.savez(path, **{**arrays, "__meta__": np.frombuffer(json.dumps(meta).encode(), np.uint8)})
    case("datasets", "meta (action subsets) rewritten", load_as(path))


def probe_policy_inputs() -> None:
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import SFDQNPolicy

    torch.manual_seed(0)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    img, j = np.zeros((2, 48, 64), np.uint8), np.zeros((2, 10), np.float32)
    frame = np.zeros((480, 640, 3), np.uint8)
    bad_batches = {
        "NaN joints": (img, np.full((2, 10), np.nan)),
        "inf joints": (img, np.full((2, 10), np.inf)),
        "joints (2, 9)": (img, np.zeros((2, 9))),
        "3 rows of joints for 2 images": (img, np.zeros((3, 10))),
        "bool joints": (img, j.astype(bool)),
        "float images": (img.astype(np.float64), j),
        "one image, no batch": (img[0], j[:1]),
        "empty batch": (img[:0], j[:0]),
    }
    for label, (images, joints) in bad_batches.items():
        case(
            "policy inputs", f"q_values: {label}", lambda i=images, k=joints: policy.q_values(i, k)
        )
        case(
            "policy inputs",
            f"greedy_actions: {label}",
            lambda i=images, k=joints: policy.greedy_actions(i, k),
        )
    for label, (fr, joints) in {
        "NaN joints": (frame, np.full(10, np.nan)),
        "inf joints": (frame, np.full(10, np.inf)),
        "11 joints": (frame, np.zeros(11)),
        "channel-first frame": (np.zeros((3, 480, 640), np.uint8), np.zeros(10)),
        "grayscale frame": (frame[..., 0], np.zeros(10)),
    }.items():
        case("policy inputs", f"decide: {label}", lambda f=fr, k=joints: policy.decide(f, k))


def probe_training() -> None:
    from sfdqn.dataset import synthetic_dataset
    from sfdqn.dqn import DQNConfig, train

    ds = synthetic_dataset(300, np.random.default_rng(0))
    train_ds, test_ds = ds.split(0.25, np.random.default_rng(1), block_units=25)
    for update in ("per_unit", "minibatch"):

        def diverge(update: str = update) -> str | None:
            h = train(train_ds, test_ds, DQNConfig.smoke(lr=1e6, update=update), seed=0,
                      progress=False)  # fmt: skip
            return None if not np.all(np.isfinite(h.loss)) else "unchanged"

        case("training", f"lr = 1e6, {update}", diverge)
    for label, kw in {
        "lr = inf": {"lr": math.inf},
        "lr = NaN": {"lr": math.nan},
        "num_steps = 1.5": {"num_steps": 1.5},
        "eval_every > num_steps": {"num_steps": 20, "eval_every": 30},
        "huber_delta < 0": {"huber_delta": -1.0},
        "adam_eps < 0": {"adam_eps": -1e-8},
    }.items():
        case("training", label, lambda kw=kw: DQNConfig.smoke(**kw) and None)


def probe_configs() -> None:
    from sfdqn.assumptions import all_configs, runtime_configs

    meaningful_negative = {
        ("RewardConfig", "reward_outside"),
        *(("ArmConfig", q) for q in ("q1", "q2", "q3_nominal", "q4_nominal", "q5")),
    }
    for cls in [*all_configs(), *runtime_configs()]:
        default = cls()
        for f in dataclasses.fields(cls):
            value = getattr(default, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            for label, bad in (("NaN", math.nan), ("inf", math.inf), ("-1", -1), ("'1'", "1")):
                if label == "-1" and (cls.__name__, f.name) in meaningful_negative:
                    continue
                case(
                    "configs",
                    f"{cls.__name__}.{f.name} = {label}",
                    lambda c=cls, n=f.name, b=bad: c(**{n: b}) and None,
                )
    from sfdqn.following import ClosedLoopConfig
    from sfdqn.presets import ReproduceConfig

    case("configs", "ClosedLoopConfig.steps = 0", lambda: ClosedLoopConfig(steps=0) and None)
    case(
        "configs",
        "ReproduceConfig.seeds = ()",
        lambda: dataclasses.replace(ReproduceConfig.smoke(), seeds=()) and None,
    )


def probe_env() -> None:
    from sfdqn.env import EnvConfig, SurfaceFollowEnv

    def failed_reset() -> str | None:
        a, b = SurfaceFollowEnv(EnvConfig.smoke()), SurfaceFollowEnv(EnvConfig.smoke())
        a.reset(seed=3)
        b.reset(seed=3)
        try:
            a.reset(seed=99, options={"joints": (9.0, 1.0)})
        except ValueError:
            pass
        same = np.array_equal(a.step(8)[0]["tactile"], b.step(8)[0]["tactile"])
        return "clear" if same else None

    case("environment", "step after a failed reset", failed_reset)


def cli(*args: str, data_dir: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "SFDQN_DATA_DIR": str(data_dir)}
    return subprocess.run(
        [sys.executable, "-m", "sfdqn.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
        check=False,
    )


def cli_case(group: str, name: str, args: tuple[str, ...], data_dir: Path) -> None:
    proc = cli(*args, data_dir=data_dir)
    lines = proc.stderr.strip().splitlines()
    if "Traceback" in proc.stderr:
        verdict, note = "crash", lines[-1][:110] if lines else ""
    elif proc.returncode == 2 and len(lines) == 1:
        verdict, note = "clear", lines[0][:110]
    elif proc.returncode == 0:
        verdict, note = "silent", ""
    else:
        verdict, note = "crash", f"status {proc.returncode}: {proc.stderr[-100:]}"
    RESULTS[group].append((name, verdict, note))


def probe_cli(tmp: Path) -> None:
    from sfdqn.fileio import with_digest
    from sfdqn.networks import NetworkConfig, build_q_net
    from sfdqn.policy import POLICY_FORMAT, SFDQNPolicy

    data = tmp / "cli-data"
    torch.manual_seed(0)
    policy = SFDQNPolicy(build_q_net(NetworkConfig(image_input="raw")))
    good = tmp / "cli.policy.pt"
    policy.save(good)
    state = {k: v.clone() for k, v in policy.q_net.state_dict().items()}
    state["head.2.bias"][:] = float("nan")
    nan = tmp / "cli-nan.policy.pt"
    network = dataclasses.asdict(policy.q_net.cfg)
    torch.save(
        with_digest(
            {"format": POLICY_FORMAT, "network": network, "contact": {}, "state_dict": state}
        ),
        nan,
    )
    a_file = tmp / "a-file"
    a_file.write_text("x")
    for name, args in {
        "train --steps 5 (less than E)": ("train", "--preset", "smoke", "--steps", "5"),
        "train --steps -5": ("train", "--preset", "smoke", "--steps", "-5"),
        "evaluate --steps 0": ("evaluate", str(good), "--preset", "smoke", "--steps", "0"),
        "evaluate a NaN policy": ("evaluate", str(nan), "--preset", "smoke", "--steps", "2"),
        "--data-dir is a file": ("reproduce", "--preset", "smoke", "--data-dir", str(a_file)),
        "unknown preset": ("train", "--preset", "nope"),
    }.items():
        cli_case("command line", name, args, data)


def probe_store(tmp: Path) -> None:
    """Damage a smoke results store in seven ways; ``reproduce`` must heal each."""
    from sfdqn.checkpoint import save_checkpoint

    base = tmp / "store-base"
    proc = cli("reproduce", "--preset", "smoke", "--quiet", data_dir=base)
    if proc.returncode != 0:
        RESULTS["results store"].append(("the undamaged run", "crash", proc.stderr[-110:]))
        return
    work = tmp / "store-work"
    shutil.copytree(base, work)
    smoke = work / "smoke"
    damaged: dict[str, Path] = {}

    policy = smoke / "train/shallow-per_unit-s0.policy.pt"
    state = torch.load(policy, weights_only=True)["state_dict"]
    raw = policy.read_bytes()
    at = raw.find(state["head.2.bias"].numpy().tobytes())
    flip(policy, at + 4 * int(state["head.2.bias"].abs().argmax()) + 3, 0x80)
    (smoke / "closed_loop.json").unlink()
    damaged["a policy: one flipped bit in head.2.bias"] = policy
    record = smoke / "train/deep-per_unit-s1.npz"
    record.write_bytes(record.read_bytes()[:-300])
    damaged["a training record: truncated"] = record
    (smoke / "train/shallow-per_unit-s1.npz").unlink()
    keys = smoke / "train/shallow-per_unit-s1.ckpt.pt"
    save_checkpoint({"learner": {}}, keys)
    damaged["a checkpoint: right tag, missing entries"] = keys
    (smoke / "train/shallow-minibatch-s1.npz").unlink()
    corrupt = smoke / "train/shallow-minibatch-s1.ckpt.pt"
    corrupt.write_bytes(np.random.default_rng(0).bytes(5000))
    damaged["a checkpoint: random bytes"] = corrupt
    best = smoke / "train/shallow-per_unit-s2.best.policy.pt"
    best.write_bytes(best.read_bytes()[:-100])
    damaged["a policy: truncated"] = best
    dataset = smoke / "dataset.npz"
    swap_action_subsets(dataset)
    damaged["the dataset: meta rewritten"] = dataset
    speed = smoke / "speed_limit.json"
    speed.write_text(speed.read_text()[:50])
    damaged["a JSON cache: truncated"] = speed

    proc = cli("reproduce", "--preset", "smoke", "--quiet", data_dir=work)

    def scrub(obj):
        if isinstance(obj, dict):
            # and every wall or CPU time; the checksum of the content covers the timings too
            drop = ("timings", "results_key", "results_checksum")
            return {k: scrub(v) for k, v in obj.items() if k not in drop and "seconds" not in k}
        return [scrub(v) for v in obj] if isinstance(obj, list) else obj

    def results(root: Path) -> str:
        return json.dumps(scrub(json.loads((root / "smoke/results.json").read_text())))

    same = proc.returncode == 0 and results(work) == results(base)
    for name, path in damaged.items():
        said = [line for line in proc.stderr.splitlines() if str(path) in line]
        if "Traceback" in proc.stderr or proc.returncode != 0:
            verdict, note = "crash", proc.stderr.strip().splitlines()[-1][:110]
        elif len(said) == 1 and same:
            verdict, note = "clear", said[0][:110]
        else:
            verdict, note = "silent", f"{len(said)} line(s); same results: {same}"
        RESULTS["results store"].append((name, verdict, note))


def quickly(fn: Callable[[], object], seconds: float = 10.0) -> Callable[[], object]:
    """``fn``, but a hang (an answer, error or not, after ``seconds``) is a crash."""
    import time

    def run() -> object:
        t0 = time.perf_counter()
        try:
            return fn()
        finally:
            if time.perf_counter() - t0 > seconds:
                raise RuntimeError(f"took {time.perf_counter() - t0:.0f} s: a hang")

    return run


def probe_sweep_specs(tmp: Path) -> None:
    from sfdqn.experiments.sweep_spec import load_spec

    head = 'preset = "smoke"\nseeds = [0]\n'
    ten = ", ".join(f"{0.05 * k:.2f}" for k in range(1, 11))
    five = ("dqn.gamma", "dqn.lr", "dqn.adam_eps", "dqn.huber_delta", "dqn.adam_beta1")
    specs = {
        "grid of 100,000 points": head + "[grid]\n" + "\n".join(f'"{f}" = [{ten}]' for f in five),
        "a bad value last in a big grid": head
        + "[grid]\n"
        + "\n".join(f'"{f}" = [{ten}]' for f in five[1:3])
        + '\n"dqn.gamma" = [0.5, 7.0]',
        "a 400-digit value": head + '[grid]\n"dqn.gamma" = [' + "9" * 400 + "]",
        "nesting 5,000 deep": head + "x = " + "[" * 5000 + "]" * 5000,
        "a name with a NUL": head + 'name = "a\\u0000b"\n[grid]\n"dqn.gamma" = [0.5]',
        "a name of 300 characters": head + f'name = "{"n" * 300}"\n[grid]\n"dqn.gamma" = [0.5]',
        "an empty grid list": head + '[grid]\n"dqn.gamma" = []',
    }
    for name, text in specs.items():
        path = tmp / f"spec-{len(RESULTS['sweep specs'])}.toml"
        path.write_text(text + "\n")
        case("sweep specs", name, quickly(lambda p=path: load_spec(p, progress=False) and None))


def probe_exports(tmp: Path) -> None:
    from sfdqn.dataset import synthetic_dataset
    from sfdqn.env import EnvConfig
    from sfdqn.experiments.online import OnlineConfig
    from sfdqn.minari_export import export_minari

    ds = synthetic_dataset(120, np.random.default_rng(0))
    env = EnvConfig.smoke()
    for name, fn in {
        "a split (not a chain) to Minari": lambda: export_minari(
            ds.subset(np.r_[0:10, 20:40]), "sfdqn/t-v0", tmp / "m", env_cfg=env
        ),
        "a Minari id without a version": lambda: export_minari(
            ds, "sfdqn/t", tmp / "m", env_cfg=env
        ),
        "a Minari id without a namespace": lambda: export_minari(
            ds, "t-v0", tmp / "m", env_cfg=env
        ),
        "an env config that is not one": lambda: export_minari(
            ds, "sfdqn/t-v0", tmp / "m", env_cfg={}
        ),
        "OnlineConfig budgets decreasing": lambda: OnlineConfig(budgets=(10, 5)),
        "OnlineConfig algorithm a2c": lambda: OnlineConfig(algorithms=("a2c",)),
        "OnlineConfig seeds (1.5,)": lambda: OnlineConfig(seeds=(1.5,)),
    }.items():
        case("exports and online", name, lambda f=fn: f() and None)


def main() -> int:
    """Run the probes and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the CLI and the store")
    parser.add_argument("--verbose", action="store_true", help="print every case")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="sfdqn-probe-") as folder:
        tmp = Path(folder)
        for probe in (
            probe_policies,
            probe_policy_names,
            probe_checkpoints,
            probe_records,
            probe_datasets,
        ):
            sub = tmp / probe.__name__
            sub.mkdir()
            probe(sub)
        probe_policy_inputs()
        probe_training()
        probe_configs()
        probe_env()
        (tmp / "specs").mkdir()
        probe_sweep_specs(tmp / "specs")
        probe_exports(tmp)
        if not args.quick:
            probe_cli(tmp)
            probe_store(tmp)
    verdicts = ("clear", "unchanged", "silent", "crash")
    print(f"{'class':22s} {'tried':>6s} " + " ".join(f"{v:>9s}" for v in verdicts))
    totals = dict.fromkeys(verdicts, 0)
    for group, rows in RESULTS.items():
        counts = {v: sum(1 for _, verdict, _ in rows if verdict == v) for v in verdicts}
        print(f"{group:22s} {len(rows):6d} " + " ".join(f"{counts[v]:9d}" for v in verdicts))
        for v in verdicts:
            totals[v] += counts[v]
    print(
        f"{'total':22s} {sum(totals.values()):6d} " + " ".join(f"{totals[v]:9d}" for v in verdicts)
    )
    for group, rows in RESULTS.items():
        for name, verdict, note in rows:
            if args.verbose or verdict in ("silent", "crash"):
                print(f"  [{verdict}] {group}: {name}  {note}")
    return 1 if totals["silent"] or totals["crash"] else 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception:  # the probe itself failed: show where
        traceback.print_exc()
        sys.exit(3)
