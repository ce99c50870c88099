"""Permeability and diffusivity tensors of a random periodic medium of disks by finite elements,
with the picture of the same medium: the reference for the picture path (`lattice = "image"`)
on a medium that no solver of the project was tuned on.

The medium: disks of random radii dropped at random (random sequential addition) in the unit
cell, periodic, none closer to another than `--gap` (so every throat is resolved by the mesh
and the picture), until the solid share reaches 1 - porosity. The same disks are rasterised to
a PNG (a pixel is solid when its centre is inside a disk; solid black, pore white, row 0 at
the top), the picture poresph reads.

The cell problems on the exact disks, the whole cell, periodic in x and y (gmsh's periodic
mesh; the degrees of freedom on the right and top sides are those of the left and bottom):
- Stokes, Taylor-Hood P2-P1, mu = 1, a unit body force along x and then y, no slip on the
  disks: k_ij / L^2 = <u_i> for the force along j (superficial velocity over the force per
  unit mass, as `analysis::flow_summary` defines k = nu U / F).
- Diffusion, P2: phi = x_j + chi, chi periodic, no normal flux on the disks:
  D_ij / d0 = <delta_ij + d chi_j / d x_i> over the cell, d*_ij = D_ij / (n d0) (eq 4.16,
  as `solver::diffusion` defines it).

Usage (--no-fem: the picture and the disks only, e.g. the same disks at other pixel counts):
  python periodic_disks.py --seed 7 --porosity 0.6 --png medium.png --pixels 1024 \
      [--disks 24] [--gap 0.02] [SIZE ...]
prints a CSV of the tensors at each mesh size (default 0.02 0.01 0.005) and writes the
picture and the disks (medium.png, medium.disks.csv).
"""
import argparse
import math

import gmsh
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from PIL import Image
from skfem import Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector, LinearForm
from skfem.helpers import ddot, div, dot, grad

from stokes_cells import generated_mesh

EPS = 1e-9


def periodic_gap(a, b):
    d = np.abs(a - b)
    d = np.minimum(d, 1.0 - d)
    return math.hypot(d[0], d[1])


def random_disks(seed, porosity, count, gap):
    """Disks (cx, cy, r) with radii drawn in [0.6, 1.4] x the mean that `count` disks of one
    radius would need for the porosity; dropped until the solid share reaches 1 - porosity
    (the last one shrunk to land on it exactly)."""
    rng = np.random.default_rng(seed)
    mean_r = math.sqrt((1.0 - porosity) / (count * math.pi))
    target = 1.0 - porosity
    disks, solid = [], 0.0
    tries = 0
    while solid < target - 1e-12:
        tries += 1
        if tries > 200000:
            raise SystemExit("could not place the disks: lower --disks or --gap")
        r = mean_r * rng.uniform(0.6, 1.4)
        r = min(r, math.sqrt((target - solid) / math.pi))
        c = rng.uniform(0.0, 1.0, 2)
        if any(periodic_gap(c, np.array(d[:2])) < r + d[2] + gap for d in disks):
            continue
        # keep every arc clear of the cell's sides (no slivers where a side grazes a disk)
        if any(abs(min(v, 1.0 - v) - r) < gap / 2 for v in c):
            continue
        disks.append((c[0], c[1], r))
        solid += math.pi * r * r
    return disks


def overlapping_disks(seed, porosity, radius, pixels):
    """Disks of one radius at uniform random centres, overlapping, each whole, until the
    picture's pore share falls to `porosity` (the model of `poresph image make random-disks`);
    centres that would graze a side of the cell are redrawn (no slivers in the mesh)."""
    rng = np.random.default_rng(seed)
    centre = (np.arange(pixels) + 0.5) / pixels
    x, y = np.meshgrid(centre, centre[::-1])
    solid = np.zeros((pixels, pixels), dtype=bool)
    disks = []
    while 1.0 - solid.mean() > porosity:
        c = rng.uniform(0.0, 1.0, 2)
        if any(abs(min(v, 1.0 - v) - radius) < 0.004 for v in c):
            continue
        disks.append((c[0], c[1], radius))
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                solid |= (x - c[0] - sx) ** 2 + (y - c[1] - sy) ** 2 < radius * radius
    return disks


def union_porosity(disks, pixels=8192):
    """The exact geometry's pore share, by pixel centres at 8192 x 8192 (error ~1e-6)."""
    centre = (np.arange(pixels) + 0.5) / pixels
    solid = np.zeros((pixels, pixels), dtype=bool)
    for cx, cy, r in disks:
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                x0, y0 = cx + sx, cy + sy
                i0, i1 = max(0, int((x0 - r) * pixels)), min(pixels, int((x0 + r) * pixels) + 2)
                j0, j1 = max(0, int((y0 - r) * pixels)), min(pixels, int((y0 + r) * pixels) + 2)
                if i0 >= i1 or j0 >= j1:
                    continue
                xs, ys = centre[i0:i1], centre[j0:j1]
                solid[j0:j1, i0:i1] |= (xs[None, :] - x0) ** 2 + (ys[:, None] - y0) ** 2 < r * r
    return 1.0 - solid.mean()


def picture(disks, pixels, path):
    """Pixel centres inside a disk (any periodic image) are solid (black)."""
    centre = (np.arange(pixels) + 0.5) / pixels
    x, y = np.meshgrid(centre, centre[::-1])  # row 0 at the top
    solid = np.zeros((pixels, pixels), dtype=bool)
    for cx, cy, r in disks:
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                solid |= (x - cx - sx) ** 2 + (y - cy - sy) ** 2 < r * r
    Image.fromarray(np.where(solid, 0, 255).astype(np.uint8)).save(path)
    return 1.0 - solid.mean()


def mesh(disks, size):
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("cell")
    occ = gmsh.model.occ
    rect = occ.addRectangle(0, 0, 0, 1, 1)
    holes = []
    for cx, cy, r in disks:
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                x, y = cx + sx, cy + sy
                if x + r > 0 and x - r < 1 and y + r > 0 and y - r < 1:
                    holes.append((2, occ.addDisk(x, y, 0, r, r)))
    occ.cut([(2, rect)], holes)
    occ.synchronize()
    bbox = gmsh.model.getEntitiesInBoundingBox
    for axis in (0, 1):
        lo = (-EPS, -EPS, -EPS, EPS, 1 + EPS, EPS) if axis == 0 else (-EPS, -EPS, -EPS, 1 + EPS, EPS, EPS)
        shift = [1.0, 0.0] if axis == 0 else [0.0, 1.0]
        for _, tag in bbox(*lo, 1):
            x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(1, tag)
            match = bbox(x0 - EPS + shift[0], y0 - EPS + shift[1], z0 - EPS,
                         x1 + EPS + shift[0], y1 + EPS + shift[1], z1 + EPS, 1)
            for _, other in match:
                ox0, oy0, _, ox1, oy1, _ = gmsh.model.getBoundingBox(1, other)
                if (abs(ox0 - x0 - shift[0]) < 1e-7 and abs(oy0 - y0 - shift[1]) < 1e-7
                        and abs(ox1 - x1 - shift[0]) < 1e-7 and abs(oy1 - y1 - shift[1]) < 1e-7):
                    t = [1, 0, 0, shift[0], 0, 1, 0, shift[1], 0, 0, 1, 0, 0, 0, 0, 1]
                    gmsh.model.mesh.setPeriodic(1, [other], [tag], t)
    gmsh.option.setNumber("Mesh.MeshSizeMax", size)
    # (overlapping disks meet at cusps and leave gaps below the mesh size: finer there)
    gmsh.option.setNumber("Mesh.MeshSizeMin", size / 8)
    return generated_mesh()


def periodic_map(locs, dofs):
    """Sparse P (all dofs x kept dofs) mapping each dof on the right or top side to its image
    on the left or bottom; `dofs` are the indices of one field component."""
    key = lambda x, y: (round(x * 1e7), round(y * 1e7))
    master = {}
    for i in dofs:
        x, y = locs[:, i]
        if x < 1 - 1e-7 and y < 1 - 1e-7:
            master[key(x, y)] = i
    target = np.empty(len(dofs), dtype=np.int64)
    for n, i in enumerate(dofs):
        x, y = locs[:, i]
        x = x - 1.0 if x > 1 - 1e-7 else x
        y = y - 1.0 if y > 1 - 1e-7 else y
        target[n] = master[key(x, y)]
    return np.asarray(dofs), target


def reduction(total, pairs):
    """P from [(dofs, targets), ...] covering all `total` dofs; columns renumbered."""
    rows = np.concatenate([d for d, _ in pairs])
    tgt = np.concatenate([t for _, t in pairs])
    kept, cols = np.unique(tgt, return_inverse=True)
    return sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(total, len(kept))), kept


def on_side(x):
    return (np.abs(x[0]) < 1e-7) | (np.abs(x[0] - 1) < 1e-7) | (np.abs(x[1]) < 1e-7) | (np.abs(x[1] - 1) < 1e-7)


def stokes(m):
    ev = Basis(m, ElementVector(ElementTriP2()), intorder=4)
    ep = Basis(m, ElementTriP1(), intorder=4)
    a = BilinearForm(lambda u, v, _: ddot(grad(u), grad(v))).assemble(ev)
    b = BilinearForm(lambda u, q, _: -div(u) * q).assemble(ev, ep)
    walls = m.boundary_facets()
    walls = walls[~on_side(m.p[:, m.facets[:, walls]].mean(axis=1))]
    fixed = ev.get_dofs(facets=walls).all()
    pu, _ = reduction(ev.N, [periodic_map(ev.doflocs, d) for d in ev.split_indices()])
    pp, _ = reduction(ep.N, [periodic_map(ep.doflocs, np.arange(ep.N))])
    free_u = np.setdiff1d(np.arange(pu.shape[1]), np.unique(pu[fixed].indices))
    pu = pu[:, free_u]
    pp = pp[:, 1:]  # the pressure's level: pinned at one node
    k = sp.bmat([[pu.T @ a @ pu, (pp.T @ b @ pu).T], [pp.T @ b @ pu, None]]).tocsc()
    lu = spla.splu(k)
    out = np.zeros((2, 2))
    for j in (0, 1):
        f = LinearForm(lambda v, _, j=j: v[j]).assemble(ev)
        rhs = np.concatenate([pu.T @ f, np.zeros(pp.shape[1])])
        u = pu @ lu.solve(rhs)[: pu.shape[1]]
        for i in (0, 1):
            out[i, j] = LinearForm(lambda v, _, i=i: v[i]).assemble(ev) @ u
    return out, k.shape[0]


def diffusion(m, porosity):
    basis = Basis(m, ElementTriP2(), intorder=4)
    a = BilinearForm(lambda u, v, _: dot(grad(u), grad(v))).assemble(basis)
    p, _ = reduction(basis.N, [periodic_map(basis.doflocs, np.arange(basis.N))])
    p = p[:, 1:]  # chi's level
    lu = spla.splu((p.T @ a @ p).tocsc())
    out = np.zeros((2, 2))
    for j in (0, 1):
        rhs = LinearForm(lambda v, _, j=j: -grad(v)[j]).assemble(basis)
        chi = p @ lu.solve(p.T @ rhs)
        for i in (0, 1):
            g = LinearForm(lambda v, _, i=i: grad(v)[i]).assemble(basis) @ chi
            area = LinearForm(lambda v, _: v).assemble(basis).sum()  # (the basis sums to 1)
            out[i, j] = ((area if i == j else 0.0) + g) / porosity
    return out


def principal(t):
    s = 0.5 * (t + t.T)
    w, v = np.linalg.eigh(s)
    angle = math.degrees(math.atan2(v[1, 1], v[0, 1]))
    angle = (angle + 90.0) % 180.0 - 90.0
    return w[1], w[0], angle


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--porosity", type=float, default=0.6)
    ap.add_argument("--disks", type=int, default=24)
    ap.add_argument("--gap", type=float, default=0.02)
    ap.add_argument("--pixels", type=int, default=1024)
    ap.add_argument("--png", default="periodic-disks.png")
    ap.add_argument("--overlap", type=float, metavar="RADIUS",
                    help="overlapping disks of this radius (fraction of the cell) instead")
    ap.add_argument("--square-array", action="store_true",
                    help="one disk at the centre instead (the check: d* against Rayleigh's series)")
    ap.add_argument("--no-fem", action="store_true", help="write the picture and the disks only")
    ap.add_argument("sizes", nargs="*", type=float)
    args = ap.parse_args()
    if args.square_array:
        disks = [(0.5, 0.5, math.sqrt((1.0 - args.porosity) / math.pi))]
    elif args.overlap:
        disks = overlapping_disks(args.seed, args.porosity, args.overlap, args.pixels)
    else:
        disks = random_disks(args.seed, args.porosity, args.disks, args.gap)
    if args.overlap:
        n = union_porosity(disks)
    else:
        n = 1.0 - sum(math.pi * r * r for _, _, r in disks)
    npx = picture(disks, args.pixels, args.png)
    with open(args.png.rsplit(".", 1)[0] + ".disks.csv", "w") as f:
        f.write("cx,cy,r\n")
        for cx, cy, r in disks:
            f.write(f"{cx:.12f},{cy:.12f},{r:.12f}\n")
    print(f"# {len(disks)} disks, porosity {n:.6f} (picture {npx:.6f}), "
          f"narrowest gap (non-overlapping) {min((periodic_gap(np.array(a[:2]), np.array(b[:2])) - a[2] - b[2] for i, a in enumerate(disks) for b in disks[i + 1:]), default=1.0):.4f}")
    if args.no_fem:
        raise SystemExit(0)
    print("mesh_size,unknowns,k_xx,k_xy,k_yx,k_yy,k1,k2,k_angle_deg,d_xx,d_xy,d_yx,d_yy,d1,d2,d_angle_deg")
    for s in args.sizes or [0.02, 0.01, 0.005]:
        m = mesh(disks, s)
        k, unknowns = stokes(m)
        d = diffusion(m, n)
        k1, k2, ka = principal(k)
        d1, d2, da = principal(d)
        print(f"{s},{unknowns},{k[0,0]:.8e},{k[0,1]:.8e},{k[1,0]:.8e},{k[1,1]:.8e},{k1:.8e},{k2:.8e},{ka:.4f},"
              f"{d[0,0]:.8e},{d[0,1]:.8e},{d[1,0]:.8e},{d[1,1]:.8e},{d1:.8e},{d2:.8e},{da:.4f}", flush=True)
