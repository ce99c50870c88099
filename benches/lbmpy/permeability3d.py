"""k_xx of a periodic voxel volume with lbmpy: the lattice-Boltzmann side of the 3D side-by-side
in BENCHMARKS.md (section "Volumes against PoreSpy and lattice Boltzmann").

D3Q19, TRT (magic parameter 3/16: bounce-back walls half-way between nodes), Guo forcing,
generated C with OpenMP, one lattice node per voxel. The volume as np.save writes it (im[x, y,
z], True = pore: PoreSpy's and `poresph image make`'s convention), one periodic cell. The body
force drives along +x; the run stops when the Darcy velocity moves by less than --tol over
--check steps. Prints one JSON line (k_xx in m^2 with --voxel-size).

    /tmp/psv/bin/pip install lbmpy
    /tmp/psv/bin/python benches/lbmpy/permeability3d.py VOLUME.npy --voxel-size 1e-5
"""

import argparse
import json
import time

import numpy as np
from lbmpy import LBMConfig, LBStencil, Method, Stencil, ForceModel
from lbmpy.lbstep import LatticeBoltzmannStep
from lbmpy.boundaries import NoSlip
import pystencils as ps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("volume")
    ap.add_argument("--voxel-size", type=float, required=True, help="m per voxel")
    ap.add_argument("--omega", type=float, default=1.0)
    ap.add_argument("--force", type=float, default=1e-6, help="lattice units")
    ap.add_argument("--tol", type=float, default=1e-5)
    ap.add_argument("--check", type=int, default=200)
    ap.add_argument("--max-steps", type=int, default=200000)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()

    solid = ~np.load(a.volume).astype(bool)
    nx, ny, nz = solid.shape
    config = ps.CreateKernelConfig(target=ps.Target.CPU)
    config.cpu.openmp.enable = True
    config.cpu.openmp.num_threads = a.threads
    lbm = LBMConfig(stencil=LBStencil(Stencil.D3Q19), method=Method.TRT, relaxation_rate=a.omega,
                    force_model=ForceModel.GUO, force=(a.force, 0.0, 0.0), compressible=False)
    t_build = time.time()
    step = LatticeBoltzmannStep(domain_size=(nx, ny, nz), periodicity=(True, True, True),
                                lbm_config=lbm, config=config)
    step.boundary_handling.set_boundary(
        NoSlip(),
        mask_callback=lambda x, y, z: solid[np.floor(x).astype(int) % nx,
                                            np.floor(y).astype(int) % ny,
                                            np.floor(z).astype(int) % nz])
    build_seconds = time.time() - t_build

    nu = (1.0 / a.omega - 0.5) / 3.0
    t0 = time.time()
    steps, last, darcy, history = 0, None, 0.0, []
    while steps < a.max_steps:
        step.run(a.check)
        steps += a.check
        u = step.velocity[:, :, :, 0]
        darcy = float(np.where(solid, 0.0, u).sum() / (nx * ny * nz))
        history.append((steps, time.time() - t0, nu * darcy / a.force))
        if last is not None and abs(darcy - last) <= a.tol * abs(darcy):
            break
        last = darcy
    seconds = time.time() - t0
    k_lattice = nu * darcy / a.force
    fluid = int((~solid).sum())
    print(json.dumps({
        "volume": a.volume, "nodes": [nx, ny, nz], "porosity": float(1 - solid.mean()),
        "steps": steps, "seconds": seconds, "build_seconds": build_seconds,
        "mlups": nx * ny * nz * steps / seconds / 1e6, "fluid_mlups": fluid * steps / seconds / 1e6,
        "k_xx": k_lattice * a.voxel_size ** 2, "k_xx_lattice": k_lattice,
        "omega": a.omega, "force": a.force, "tol": a.tol,
        "history": [(s, round(t, 2), k * a.voxel_size ** 2) for s, t, k in history],
    }))


if __name__ == "__main__":
    main()
