"""Formation factor of a voxel volume with PoreSpy's finite-difference tortuosity: the
finite-difference side of the side-by-side in BENCHMARKS.md ("Volumes against PoreSpy").

`porespy.simulations.tortuosity_fd` solves Laplace's equation on the pore voxels (one unknown
per voxel, faces between pore voxels conduct, solid faces are closed: the staircase medium),
with a fixed concentration on the inlet and outlet faces along `axis` (not periodic), by PyAMG.
Its formation factor is D_AB / D_eff with D_eff the flux over the whole cross-section, so
F = 1 / (n d*) as poresph reports it, and its tortuosity n F = 1 / d*.

    python -m venv /tmp/psv && /tmp/psv/bin/pip install porespy
    /tmp/psv/bin/python benches/porespy/formation_factor.py VOLUME.npy [--axis 0]

The volume as PoreSpy and `poresph image make` write it: np.save of im[x, y, z], True = pore.
Prints one JSON line: F, tortuosity, porosities, wall seconds of the solve.
"""

import argparse
import json
import time

import numpy as np
import porespy as ps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("volume")
    ap.add_argument("--axis", type=int, default=0)
    ap.add_argument("--ftol", type=float, default=1e-4, help="inlet/outlet flux mismatch")
    args = ap.parse_args()
    im = np.load(args.volume).astype(bool)
    t0 = time.perf_counter()
    r = ps.simulations.tortuosity_fd(im, axis=args.axis, ftol=args.ftol)
    wall = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "volume": args.volume,
                "shape": list(im.shape),
                "axis": args.axis,
                "formation_factor": float(r.formation_factor),
                "tortuosity": float(r.tortuosity),
                "porosity": float(r.original_porosity),
                "effective_porosity": float(r.effective_porosity),
                "converged": bool(getattr(r, "converged", True)),
                "wall_s": wall,
                "porespy": ps.__version__,
            }
        )
    )


if __name__ == "__main__":
    main()
