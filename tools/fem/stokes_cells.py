"""Permeability of periodic arrays of cylinders by Taylor-Hood (P2-P1) finite elements.

Stokes flow driven by a unit body force along x on a symmetry-reduced cell: every straight side of
the rectangle is a mirror line of the lattice through cylinder centres or between them, where
u_y = 0 and the tangential traction vanishes (y = const) or the normal traction is the common
pressure level (x = const, by fore-aft symmetry of Stokes flow). No-slip on the arcs.
k = <u_x> / f with mu = 1 and f = 1: the superficial velocity over the driving force per unit
mass, as `analysis::flow_summary` defines it (k = nu U / F).

Usage: python stokes_cells.py [--porosity N ...] [SIZE ...]
(prints a CSV of k / L^2 by lattice, porosity and mesh size; default porosities 0.3-0.6)
"""
import math
import sys

import gmsh
import numpy as np
from skfem import (Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector, LinearForm,
                   MeshTri, bmat, condense, solve)
from skfem.helpers import ddot, div, grad


def cell(lattice, porosity):
    """(width, height, radius, centres) of the quarter cell with L1 = 1."""
    if lattice == "square":
        w, h = 0.5, 0.5
        r = math.sqrt((1.0 - porosity) / math.pi)
        return w, h, r, [(0.0, 0.0)]
    if lattice == "hexagonal":
        w, h = 0.5, math.sqrt(3.0) / 2.0
        # two cylinders in the L1 x sqrt(3) L1 cell: 2 pi r^2 = (1 - n) sqrt(3)
        r = math.sqrt((1.0 - porosity) * math.sqrt(3.0) / (2.0 * math.pi))
        return w, h, r, [(0.0, 0.0), (w, h)]
    raise ValueError(lattice)


def mesh(w, h, inclusions, size):
    """The cell [0, w] x [0, h] minus the ellipses (cx, cy, a, b), a >= b along x (a = b: a
    circle), meshed with triangles of `size` (shared with diffusion_cells.py)."""
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("cell")
    rect = gmsh.model.occ.addRectangle(0, 0, 0, w, h)
    holes = [(2, gmsh.model.occ.addDisk(cx, cy, 0, a, b)) for cx, cy, a, b in inclusions]
    gmsh.model.occ.cut([(2, rect)], holes)
    gmsh.model.occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    gmsh.option.setNumber("Mesh.MeshSizeMin", size)
    return generated_mesh()


def generated_mesh():
    """Meshes the current gmsh model in 2D, closes gmsh and returns the triangles as scikit-fem's
    MeshTri (shared with periodic_disks.py)."""
    gmsh.model.mesh.generate(2)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    index = {t: i for i, t in enumerate(tags)}
    _, elems = gmsh.model.mesh.getElementsByType(2)
    gmsh.finalize()
    p = coords.reshape(-1, 3)[:, :2].T
    t = np.array([index[e] for e in elems]).reshape(-1, 3).T
    return MeshTri(p, t)


def permeability(lattice, porosity, size):
    w, h, r, centres = cell(lattice, porosity)
    m = mesh(w, h, [(x, y, r, r) for x, y in centres], size)
    ev, ep = ElementVector(ElementTriP2()), ElementTriP1()
    bu, bp = Basis(m, ev, intorder=4), Basis(m, ep, intorder=4)

    @BilinearForm
    def viscous(u, v, _):
        return ddot(grad(u), grad(v))

    @BilinearForm
    def pressure(u, q, _):
        return -div(u) * q

    @LinearForm
    def body(v, _):
        return v[0]

    a, b = viscous.assemble(bu), pressure.assemble(bu, bp)
    f = body.assemble(bu)
    k_mat = bmat([[a, b.T], [b, None]], "csr")
    rhs = np.concatenate([f, np.zeros(bp.N)])

    def on_arc(x):
        return np.any([np.abs(np.hypot(x[0] - cx, x[1] - cy) - r) < 1e-9 + 0.2 * size * size / r
                       for cx, cy in centres], axis=0)

    arc = bu.get_dofs(lambda x: on_arc(x)).all()
    sides = bu.get_dofs(lambda x: (np.abs(x[1]) < 1e-12) | (np.abs(x[1] - h) < 1e-12)
                        | (np.abs(x[0]) < 1e-12) | (np.abs(x[0] - w) < 1e-12)).keep("u^2").all()
    fixed = np.unique(np.concatenate([arc, sides]))
    sol = solve(*condense(k_mat, rhs, D=fixed))
    u = sol[: bu.N]
    flux = LinearForm(lambda v, w_: w_["u"][0] * v).assemble(bp, u=bu.interpolate(u)).sum()
    fluid_area = w * h - sum(math.pi * r * r / 4.0 for _ in centres)
    n = fluid_area / (w * h)
    return flux / (w * h), n, m.t.shape[1]


if __name__ == "__main__":
    args, porosities = sys.argv[1:], []
    while args and args[0] == "--porosity":
        porosities.append(float(args[1]))
        args = args[2:]
    cases = [(lat, n) for lat in ("square", "hexagonal") for n in (porosities or (0.3, 0.4, 0.5, 0.6))]
    sizes = [float(s) for s in args] or [0.02, 0.01, 0.005]
    print("lattice,porosity,mesh_size,triangles,k_over_L1sq")
    for lat, n in cases:
        for s in sizes:
            k, n_mesh, tri = permeability(lat, n, s)
            print(f"{lat},{n},{s},{tri},{k:.8e}", flush=True)
