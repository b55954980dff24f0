"""Tactile frames per second of the simulated GelSight, beside taxim's own renderer.

Run from the repository root (one core: both processes are pinned with ``taskset``)::

    .venv/bin/python benchmarks/bench_render.py            # our paths, then the peer
    .venv/bin/python benchmarks/bench_render.py --smoke    # a few frames only

The peer runs in ``.venv-bench`` (see ``benchmarks/README.md``) on the same height maps: the
surface under the gel of each typical-contact state, 480x640, in taxim's convention. Results go
to ``data/bench_render.json`` (read by chapter 3).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ONE_THREAD = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
}
ROOT = Path(__file__).resolve().parents[1]
PEER_PYTHON = ROOT / ".venv-bench" / "bin" / "python"
OUT = ROOT / "data" / "bench_render.json"


def run_peer(maps_path: Path, repeats: int) -> None:
    """Inside .venv-bench: time taxim's JAX CPU renderer on the saved height maps."""
    import numpy as np
    from taxim import Taxim

    maps = np.load(maps_path)
    sim = Taxim(backend="jax", device="cpu")
    for with_shadow in (False, True):
        np.asarray(sim.render(maps[0], with_shadow=with_shadow))  # compile
    out = {}
    for with_shadow in (False, True):
        start = time.perf_counter()
        for _ in range(repeats):
            for hm in maps:
                np.asarray(sim.render(hm, with_shadow=with_shadow))
        out["taxim_shadow" if with_shadow else "taxim"] = (
            repeats * len(maps) / (time.perf_counter() - start)
        )
    print(json.dumps(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="a few frames only")
    parser.add_argument("--peer", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--repeats", type=int, default=2, help="passes of the peer over the maps")
    args = parser.parse_args()
    if args.peer is not None:
        run_peer(args.peer, args.repeats)
        return
    os.environ.update(ONE_THREAD)
    import cv2
    import numpy as np

    from sfdqn.env import SurfaceFollowEnv
    from sfdqn.experiments.render_speed import SpeedConfig, height_map, measure, typical_states

    cv2.setNumThreads(1)
    cfg = SpeedConfig.smoke() if args.smoke else SpeedConfig()
    ours = measure(cfg)
    env = SurfaceFollowEnv()
    maps = np.stack([height_map(s.world, env) for s in typical_states(cfg, env)])
    maps_path = ROOT / "data" / "bench_height_maps.npy"
    maps_path.parent.mkdir(exist_ok=True)
    np.save(maps_path, maps)
    results = {
        "ours": ours,
        "threads": 1,
        "frames_per_state": cfg.repeats,
        "states": cfg.num_states,
    }
    if PEER_PYTHON.exists():
        cmd = [
            "taskset",
            "-c",
            "0",
            str(PEER_PYTHON),
            __file__,
            "--peer",
            str(maps_path),
            "--repeats",
            "1" if args.smoke else str(args.repeats),
        ]
        proc = subprocess.run(
            cmd, capture_output=True, text=True, env={**os.environ, **ONE_THREAD}, check=False
        )
        if proc.returncode == 0:
            results["peer"] = json.loads(proc.stdout.strip().splitlines()[-1])
            results["ratio_full_vs_taxim"] = ours["full"] / results["peer"]["taxim"]
            results["ratio_full_vs_taxim_shadow"] = ours["full"] / results["peer"]["taxim_shadow"]
        else:
            print("peer failed:", proc.stderr[-2000:], file=sys.stderr)
    else:
        print(
            f"no peer: create {PEER_PYTHON.parent.parent} (benchmarks/README.md)", file=sys.stderr
        )
    OUT.write_text(json.dumps(results, indent=2))
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
