"""Formation factor of a periodic voxel volume by finite differences with periodic boundaries:
the same closure problem poresph solves (a unit macroscopic gradient over a periodic cell), on
the staircase medium of the voxels. The companion of formation_factor.py (PoreSpy's
`tortuosity_fd`, which fixes the concentration on an inlet and an outlet face instead).

Unknowns: the periodic part chi of the potential phi = x_axis + chi on every pore voxel; each
face between two pore voxels conducts (unit conductance), solid faces are closed. Solved by
conjugate gradients preconditioned with PyAMG's smoothed aggregation. The effective
conductivity over the whole volume is the mean flux through the +axis faces, and
F = 1 / K_eff (PoreSpy's D_AB / D_eff), d* = K_eff / n.

    /tmp/psv/bin/python benches/porespy/periodic_fd.py VOLUME.npy [--axis 0]

The volume as np.save writes it: im[x, y, z], True = pore. Prints one JSON line.
"""

import argparse
import json
import time

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("volume")
    ap.add_argument("--axis", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-10)
    args = ap.parse_args()
    im = np.load(args.volume).astype(bool)
    t0 = time.perf_counter()
    n = im.size
    index = -np.ones(im.shape, dtype=np.int64)
    index[im] = np.arange(im.sum())
    m = int(im.sum())
    rows, cols = [], []
    b = np.zeros(m)
    for ax in range(3):
        nb = np.roll(im, -1, axis=ax)  # the +ax neighbour is pore
        both = im & nb
        i = index[both]
        j = np.roll(index, -1, axis=ax)[both]
        rows.append(i)
        cols.append(j)
        if ax == args.axis:
            # phi_j - phi_i = 1 + chi_j - chi_i across every +axis face: the right side moves
            # the 1 over (flux out of i along +axis, into j)
            np.add.at(b, i, 1.0)
            np.add.at(b, j, -1.0)
    i = np.concatenate(rows)
    j = np.concatenate(cols)
    w = np.ones(len(i))
    a = sp.coo_matrix((np.concatenate([-w, -w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(m, m)).tocsr()
    deg = -np.asarray(a.sum(axis=1)).ravel()
    a = a + sp.diags(deg)
    # L chi = sum_j (chi_j - chi_i)... written as (D - W) chi = b with b_i = sum over +axis faces
    # of (+1 out of i, -1 into j): the divergence of the unit gradient's fluxes
    ml = pyamg.smoothed_aggregation_solver(a.tocsr(), symmetry="symmetric")
    chi = ml.solve(b, tol=args.tol, accel="cg", maxiter=2000)
    resid = np.linalg.norm(b - a @ chi) / np.linalg.norm(b)
    # flux through the +axis faces: phi_j - phi_i = 1 + chi_j - chi_i, flowing from j to i
    # (the potential rises along +axis, the flux runs down it), its mean over the volume
    ax = args.axis
    nb = np.roll(im, -1, axis=ax)
    both = im & nb
    fi = index[both]
    fj = np.roll(index, -1, axis=ax)[both]
    k_eff = float(np.sum(1.0 + chi[fj] - chi[fi]) / n)
    wall = time.perf_counter() - t0
    porosity = float(im.mean())
    print(
        json.dumps(
            {
                "volume": args.volume,
                "shape": list(im.shape),
                "axis": args.axis,
                "formation_factor": 1.0 / k_eff,
                "d_star": k_eff / porosity,
                "porosity": porosity,
                "relative_residual": float(resid),
                "wall_s": wall,
            }
        )
    )


if __name__ == "__main__":
    main()
