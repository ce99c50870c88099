"""k_xx of a periodic pixel medium with lbmpy: the lattice-Boltzmann side of the side-by-side in
BENCHMARKS.md (section "Pixel media against lattice Boltzmann").

D2Q9, TRT (magic parameter 3/16: bounce-back walls half-way between nodes), Guo forcing,
generated C with OpenMP. Solid pixels are black (the poresph convention); the picture is one
periodic cell, x along the columns, y up the rows. The body force drives along +x; the run stops
when the Darcy velocity moves by less than --tol over --check steps. Prints one JSON line.

    python -m venv /tmp/lbm && /tmp/lbm/bin/pip install lbmpy pillow matplotlib
    /tmp/lbm/bin/python benches/lbmpy/permeability.py benches/lbmpy/random-disks-512.png \
        --pixel-size 2.5e-6 [--upsample 2]
"""

import argparse
import json
import time

import numpy as np
from PIL import Image
import pystencils as ps
from lbmpy import LBMConfig, LBStencil, Method, Stencil, ForceModel
from lbmpy.lbstep import LatticeBoltzmannStep
from lbmpy.boundaries import NoSlip


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("image")
    ap.add_argument("--pixel-size", type=float, required=True, help="m per pixel of the picture")
    ap.add_argument("--upsample", type=int, default=1, help="lattice nodes per pixel (nearest neighbour)")
    ap.add_argument("--omega", type=float, default=1.0)
    ap.add_argument("--force", type=float, default=1e-6, help="lattice units")
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--check", type=int, default=500)
    ap.add_argument("--max-steps", type=int, default=400000)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()

    grey = np.array(Image.open(a.image).convert("L"))
    solid_rows = grey < 128  # row 0 is the top
    if a.upsample > 1:
        solid_rows = np.kron(solid_rows, np.ones((a.upsample, a.upsample), dtype=bool))
    # lbmpy indexes [x, y] with y up: x = column, y = rows counted from the bottom
    solid = np.ascontiguousarray(solid_rows[::-1, :].T)
    nx, ny = solid.shape
    dx = a.pixel_size / a.upsample

    config = ps.CreateKernelConfig(target=ps.Target.CPU)
    config.cpu.openmp.enable = True
    config.cpu.openmp.num_threads = a.threads
    lbm = LBMConfig(stencil=LBStencil(Stencil.D2Q9), method=Method.TRT, relaxation_rate=a.omega,
                    force_model=ForceModel.GUO, force=(a.force, 0.0), compressible=False)
    t_build = time.time()
    step = LatticeBoltzmannStep(domain_size=(nx, ny), periodicity=(True, True), lbm_config=lbm, config=config)
    step.boundary_handling.set_boundary(NoSlip(), mask_callback=lambda x, y: solid[np.floor(x).astype(int) % nx, np.floor(y).astype(int) % ny])
    build_seconds = time.time() - t_build

    nu = (1.0 / a.omega - 0.5) / 3.0
    t0 = time.time()
    steps = 0
    last = None
    darcy = 0.0
    while steps < a.max_steps:
        step.run(a.check)
        steps += a.check
        u = step.velocity[:, :, 0]
        darcy = float(np.where(solid, 0.0, u).sum() / (nx * ny))
        if last is not None and abs(darcy - last) <= a.tol * abs(darcy):
            break
        last = darcy
    seconds = time.time() - t0
    k_lattice = nu * darcy / a.force
    print(json.dumps({
        "image": a.image, "nodes": [nx, ny], "upsample": a.upsample, "porosity": float(1 - solid.mean()),
        "steps": steps, "seconds": seconds, "build_seconds": build_seconds,
        "mlups": nx * ny * steps / seconds / 1e6, "k_xx": k_lattice * dx * dx, "k_xx_lattice": k_lattice,
        "omega": a.omega, "force": a.force, "tol": a.tol,
    }))


if __name__ == "__main__":
    main()
