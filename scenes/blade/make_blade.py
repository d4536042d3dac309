#!/usr/bin/env python3
"""Writes a turbine-blade-like STL part: a cambered aerofoil section swept
along the span with taper and twist, closed by flat end caps.

The section is a NACA four-digit aerofoil (Abbott & von Doenhoff, *Theory of
Wing Sections*, 1959, section 6.4) with a closed trailing edge (the last
thickness coefficient -0.1036 instead of -0.1015). Each section has the same
chordwise stations on its pressure and suction sides (cosine spacing, dense
at both edges), so a cap is a strip of quadrilaterals between the two sides,
and the whole mesh is closed, manifold and outward-oriented: what
`calor` asks of an STL part.

    python3 make_blade.py                           # blade.stl, the scene's part
    python3 make_blade.py --stations 250 --sections 101 --out big.stl

Triangles: 4 (n - 1)(s - 1) on the sides and 4 (n - 2) on the two caps,
for n stations per side and s sections. Sizes are in metres. The output is
binary STL and depends only on the arguments (no randomness, no dates), so
the same arguments write the same bytes. The geometry is generated here and
is in the public domain.
"""
import argparse
import math
import struct


def section(m, p, t, n):
    """Upper and lower surface points (x, y) of a NACA mpxx section of unit
    chord, at n cosine-spaced stations from the leading edge (x = 0) to the
    trailing edge (x = 1); both sides share their first and last points."""
    upper, lower = [], []
    for i in range(n):
        x = 0.5 * (1.0 - math.cos(math.pi * i / (n - 1)))
        yt = 5.0 * t * (0.2969 * math.sqrt(x) - 0.1260 * x - 0.3516 * x**2 + 0.2843 * x**3 - 0.1036 * x**4)
        if x < p:
            yc, dyc = m / p**2 * (2 * p * x - x * x), 2 * m / p**2 * (p - x)
        else:
            yc, dyc = m / (1 - p) ** 2 * (1 - 2 * p + 2 * p * x - x * x), 2 * m / (1 - p) ** 2 * (p - x)
        th = math.atan(dyc)
        if i in (0, n - 1):
            yt = 0.0
        upper.append((x - yt * math.sin(th), yc + yt * math.cos(th)))
        lower.append((x + yt * math.sin(th), yc - yt * math.cos(th)))
    return upper, lower


def blade(args):
    up, lo = section(args.camber, args.camber_position, args.thickness, args.stations)
    n = args.stations
    # One ring per section: leading edge, suction side, trailing edge, pressure side back.
    ring2d = up + lo[-2:0:-1]
    verts = []
    for k in range(args.sections):
        f = k / (args.sections - 1)
        z = args.span * f
        chord = args.root_chord + (args.tip_chord - args.root_chord) * f
        a = math.radians(args.twist) * f
        ca, sa = math.cos(a), math.sin(a)
        for (x, y) in ring2d:
            # Stacked on the quarter chord, twisted about it.
            xs, ys = (x - 0.25) * chord, y * chord
            verts.append((ca * xs - sa * ys, sa * xs + ca * ys, z))
    r = len(ring2d)
    at = lambda k, j: k * r + j % r
    tris = []
    for k in range(args.sections - 1):
        for j in range(r):
            a, b, c, d = at(k, j), at(k, j + 1), at(k + 1, j + 1), at(k + 1, j)
            tris += [(a, d, c), (a, c, b)]
    # Caps: strips between the suction side (ring index i) and the pressure
    # side (ring index r - i) at the same station; the edges are triangles.
    for k, flip in ((0, True), (args.sections - 1, False)):
        def side(i, lower):
            if i == 0:
                return at(k, 0)
            if i == n - 1:
                return at(k, n - 1)
            return at(k, r - i if lower else i)
        for i in range(n - 1):
            u0, u1, l0, l1 = side(i, False), side(i + 1, False), side(i, True), side(i + 1, True)
            quad = [(u0, u1, l1), (u0, l1, l0)]
            for t in quad:
                if u0 == l0 and t[0] == t[2]:
                    continue
                if u1 == l1 and t[1] == t[2]:
                    continue
                tris.append(t if flip else (t[0], t[2], t[1]))
    return verts, tris


def write(path, verts, tris):
    with open(path, "wb") as f:
        f.write(b"calor blade (make_blade.py)".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            p = [verts[i] for i in t]
            e1 = [p[1][q] - p[0][q] for q in range(3)]
            e2 = [p[2][q] - p[0][q] for q in range(3)]
            nx, ny, nz = e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]
            ln = math.sqrt(nx * nx + ny * ny + nz * nz) or 1.0
            f.write(struct.pack("<3f", nx / ln, ny / ln, nz / ln))
            for v in p:
                f.write(struct.pack("<3f", *v))
            f.write(b"\0\0")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stations", type=int, default=60, help="chordwise stations per side (default 60)")
    ap.add_argument("--sections", type=int, default=41, help="spanwise sections (default 41)")
    ap.add_argument("--span", type=float, default=0.08, help="span [m] (default 0.08)")
    ap.add_argument("--root-chord", type=float, default=0.04, help="chord at the root [m] (default 0.04)")
    ap.add_argument("--tip-chord", type=float, default=0.03, help="chord at the tip [m] (default 0.03)")
    ap.add_argument("--twist", type=float, default=25.0, help="twist from root to tip [degrees] (default 25)")
    ap.add_argument("--camber", type=float, default=0.06, help="maximum camber / chord (default 0.06)")
    ap.add_argument("--camber-position", type=float, default=0.4, help="its place / chord (default 0.4)")
    ap.add_argument("--thickness", type=float, default=0.15, help="maximum thickness / chord (default 0.15)")
    ap.add_argument("--out", default="blade.stl", help="output file (default blade.stl)")
    a = ap.parse_args()
    if a.stations < 3 or a.sections < 2:
        ap.error("--stations must be at least 3 and --sections at least 2")
    verts, tris = blade(a)
    write(a.out, verts, tris)
    print(f"{a.out}: {len(tris)} triangles")


if __name__ == "__main__":
    main()
