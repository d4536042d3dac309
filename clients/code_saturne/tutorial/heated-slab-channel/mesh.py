"""Meshes of the tutorial, written directly in gmsh's MSH 2.2 format (the
format both code_saturne's preprocessor and SYRTHES's convert2syrthes4 read;
no gmsh needed):

- ``channel.msh``: the air channel, NX x NY hexahedra, one cell deep in z.
  Physical groups (code_saturne's face groups "1".."5"): 1 inlet (x = 0),
  2 outlet (x = LX), 3 the wall over the slab (y = 0), 4 the top wall
  (y = H), 5 the two sides (z = 0 and z = DEPTH).
- ``slab.msh``: the slab under it for SYRTHES, NX x NS hexahedra cut into
  6 tetrahedra each, with 3 tags per element as convert2syrthes4 wants.
  Boundary references: 1 the coupled top (y = 0), 2 the heated bottom
  (y = -T), 3 the rest (insulated).

    python3 mesh.py [--nx 80] [--ny 10] [--ns 4] [--out DIR]
"""
import argparse
import os

# Geometry [m]: the channel LX x H over a slab LX x T, DEPTH deep.
LX, H, T, DEPTH = 0.1, 0.01, 0.005, 0.01


def grid(nx, ny, y0, y1):
    """Nodes of an (nx+1) x (ny+1) x 2 grid over [0, LX] x [y0, y1] x [0, DEPTH]."""
    nodes = {}
    for k in range(2):
        for j in range(ny + 1):
            for i in range(nx + 1):
                nodes[(i, j, k)] = (len(nodes) + 1, (LX * i / nx, y0 + (y1 - y0) * j / ny, DEPTH * k))
    return nodes


def write(path, nodes, elements):
    with open(path, "w") as f:
        f.write("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n%d\n" % len(nodes))
        for n, (x, y, z) in sorted(nodes.values()):
            f.write("%d %.17g %.17g %.17g\n" % (n, x, y, z))
        f.write("$EndNodes\n$Elements\n%d\n" % len(elements))
        for e, (kind, phys, conn) in enumerate(elements, 1):
            # 3 tags: physical group, elementary entity, mesh partition
            f.write("%d %d 3 %d %d 0 %s\n" % (e, kind, phys, phys, " ".join(map(str, conn))))
        f.write("$EndElements\n")


QUAD, HEX, TRI, TET = 3, 5, 2, 4


def hex_corners(id_, i, j):
    """The node ids of cell (i, j)'s hexahedron in gmsh's corner order."""
    return [id_(i, j, 0), id_(i + 1, j, 0), id_(i + 1, j + 1, 0), id_(i, j + 1, 0),
            id_(i, j, 1), id_(i + 1, j, 1), id_(i + 1, j + 1, 1), id_(i, j + 1, 1)]


def channel(nx, ny):
    n = grid(nx, ny, 0.0, H)
    id_ = lambda i, j, k: n[(i, j, k)][0]
    els = []
    for j in range(ny):
        for i in range(nx):
            c = hex_corners(id_, i, j)
            els.append((HEX, 10, c))
    for j in range(ny):
        els.append((QUAD, 1, [id_(0, j, 0), id_(0, j, 1), id_(0, j + 1, 1), id_(0, j + 1, 0)]))
        els.append((QUAD, 2, [id_(nx, j, 0), id_(nx, j + 1, 0), id_(nx, j + 1, 1), id_(nx, j, 1)]))
    for i in range(nx):
        els.append((QUAD, 3, [id_(i, 0, 0), id_(i + 1, 0, 0), id_(i + 1, 0, 1), id_(i, 0, 1)]))
        els.append((QUAD, 4, [id_(i, ny, 0), id_(i, ny, 1), id_(i + 1, ny, 1), id_(i + 1, ny, 0)]))
    for j in range(ny):
        for i in range(nx):
            els.append((QUAD, 5, [id_(i, j, 0), id_(i, j + 1, 0), id_(i + 1, j + 1, 0), id_(i + 1, j, 0)]))
            els.append((QUAD, 5, [id_(i, j, 1), id_(i + 1, j, 1), id_(i + 1, j + 1, 1), id_(i, j + 1, 1)]))
    return n, els


# A hexahedron (corners 0..7 as in gmsh) cut into 6 tetrahedra around its 0-6 diagonal.
SIX = [(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)]


def slab(nx, ns):
    n = grid(nx, ns, -T, 0.0)
    id_ = lambda i, j, k: n[(i, j, k)][0]
    els = []
    for j in range(ns):
        for i in range(nx):
            c = hex_corners(id_, i, j)
            for t in SIX:
                els.append((TET, 10, [c[v] for v in t]))
    # Boundary triangles: each face of the box, its quads cut along the same
    # diagonals as the tetrahedra's faces (corner 0-6 cuts: see SIX).
    def quad(a, b, c, d, ref):
        els.append((TRI, ref, [a, b, c]))
        els.append((TRI, ref, [a, c, d]))
    for i in range(nx):
        quad(id_(i, ns, 0), id_(i, ns, 1), id_(i + 1, ns, 1), id_(i + 1, ns, 0), 1)  # top (y = 0)
        quad(id_(i, 0, 0), id_(i + 1, 0, 0), id_(i + 1, 0, 1), id_(i, 0, 1), 2)      # bottom (y = -T)
    for j in range(ns):
        quad(id_(0, j, 0), id_(0, j, 1), id_(0, j + 1, 1), id_(0, j + 1, 0), 3)
        quad(id_(nx, j, 0), id_(nx, j + 1, 0), id_(nx, j + 1, 1), id_(nx, j, 1), 3)
        for i in range(nx):
            quad(id_(i, j, 0), id_(i, j + 1, 0), id_(i + 1, j + 1, 0), id_(i + 1, j, 0), 3)
            quad(id_(i, j, 1), id_(i + 1, j, 1), id_(i + 1, j + 1, 1), id_(i, j + 1, 1), 3)
    return n, els


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--nx", type=int, default=80, help="cells along the flow (default 80)")
    p.add_argument("--ny", type=int, default=10, help="cells across the channel (default 10)")
    p.add_argument("--ns", type=int, default=4, help="cells across the slab (default 4)")
    p.add_argument("--out", default=".", help="folder for channel.msh and slab.msh")
    a = p.parse_args()
    for v, name in ((a.nx, "--nx"), (a.ny, "--ny"), (a.ns, "--ns")):
        if v < 1:
            p.error(f"{name} must be at least 1")
    os.makedirs(a.out, exist_ok=True)
    write(os.path.join(a.out, "channel.msh"), *channel(a.nx, a.ny))
    write(os.path.join(a.out, "slab.msh"), *slab(a.nx, a.ns))


if __name__ == "__main__":
    main()
