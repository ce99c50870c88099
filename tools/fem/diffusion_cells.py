"""Effective diffusivity d* of periodic arrays of impermeable cylinders (circles or ellipses) by
P2 finite elements: the independent reference of the diffusion cases that have no series.

The cell problem of a mean gradient along x on a symmetry-reduced cell: every straight side is
a mirror line of the array, through inclusion centres or between them, so the potential is
constant on the sides x = const (phi = 0 and phi = w: a unit mean gradient) and has no normal
flux on y = const and on the solid. D_eff / d0 = (1 / (w h)) integral of dphi/dx over the fluid,
and d* = D_eff / (n d0), as `solver::diffusion` defines it (eq 4.16). The same mesh with the
roles of x and y exchanged gives the second principal value.

An ellipse turned by 45 degrees in a square array (Table 4.3's sq rows) is the centred
rectangular array of ellipses along the axes, in the frame of the ellipse: a cell of
sqrt(2) L x sqrt(2) L with ellipses at its corners and centre, reduced to its quarter with the
quarter ellipses at (0, 0) and (w, h). d1 is along the major axis, d2 across it.

Usage: python diffusion_cells.py [SIZE ...]   (prints a CSV; about 2 minutes on 2 cores)
"""
import math
import sys

import numpy as np
from skfem import Basis, BilinearForm, ElementTriP2, Functional, LinearForm, condense, solve
from skfem.helpers import dot, grad

from stokes_cells import mesh


def d_star(w, h, inclusions, size):
    """(d* along x, d* along y, triangles)."""
    m = mesh(w, h, inclusions, size)
    basis = Basis(m, ElementTriP2(), intorder=4)
    a = BilinearForm(lambda u, v, _: dot(grad(u), grad(v))).assemble(basis)
    zero = LinearForm(lambda v, _: 0.0 * v).assemble(basis)
    solid = sum(math.pi * ea * eb / 4.0 for _, _, ea, eb in inclusions)
    n = 1.0 - solid / (w * h)
    out = []
    for axis, length in ((0, w), (1, h)):
        low = basis.get_dofs(lambda p: np.abs(p[axis]) < 1e-12).all()
        high = basis.get_dofs(lambda p: np.abs(p[axis] - length) < 1e-12).all()
        phi = np.zeros(basis.N)
        phi[high] = length
        fixed = np.concatenate([low, high])
        phi = solve(*condense(a, zero, x=phi, D=fixed))
        flux = Functional(lambda wf: wf["phi"].grad[axis]).assemble(basis, phi=basis.interpolate(phi))
        out.append(flux / (w * h) / n)
    return out[0], out[1], m.t.shape[1]


def cases():
    # square array of circles at n = 0.6 (Rayleigh 0.708919): the check of the method
    r = math.sqrt(0.4 / math.pi)
    yield "square-circle-n0.6", 0.5, 0.5, [(0.0, 0.0, r, r)]
    # Table 4.3 sq8: n = 0.8, a/b = 2, 45 degrees, in the ellipse's frame (L = 1)
    b = math.sqrt((1.0 - 0.8) / (2.0 * math.pi))
    w = math.sqrt(2.0) / 2.0
    yield "square-ellipse-n0.8-ab2-45deg", w, w, [(0.0, 0.0, 2.0 * b, b), (w, w, 2.0 * b, b)]


if __name__ == "__main__":
    sizes = [float(s) for s in sys.argv[1:]] or [0.02, 0.01, 0.005]
    print("case,mesh_size,triangles,d_along_x,d_along_y")
    for name, w, h, inc in cases():
        for s in sizes:
            dx, dy, tri = d_star(w, h, inc, s)
            print(f"{name},{s},{tri},{dx:.8e},{dy:.8e}", flush=True)
