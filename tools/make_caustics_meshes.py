#!/usr/bin/env python3
"""Writes the PLY meshes of docs/examples/caustics.xml, one in each PLY encoding:

* glass-ball.ply   binary_little_endian: a unit icosphere (3 subdivisions, 1280 triangles)
                   with its exact normals;
* mirror.ply       ascii: the square [-1, 1]² at z = 0 as two triangles (normal +z);
* pedestal.ply     binary_big_endian: a hexagonal prism of radius 1 from y = 0 to y = 1,
                   triangles, no normals.

Mitsuba 3's PLY reader takes triangle faces only (a quad is "incompatible contents"), so
every face here is a triangle, although bdpm's reader fans polygons of any size.

Faces wind counter-clockwise seen from outside (bdpm's and Mitsuba's front side). Run from
the repository root: python3 tools/make_caustics_meshes.py
"""

import math
import struct

OUT = "docs/examples/caustics/"


def icosphere(levels):
    t = (1 + math.sqrt(5)) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [norm(p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(levels):
        mid = {}

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                pa, pb = v[a], v[b]
                v.append(norm(tuple((x + y) / 2 for x, y in zip(pa, pb))))
                mid[k] = len(v) - 1
            return mid[k]

        nf = []
        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return v, f


def norm(p):
    n = math.sqrt(sum(x * x for x in p))
    return tuple(x / n for x in p)


def header(fmt, nv, nf, normals):
    h = ["ply", f"format {fmt} 1.0", "comment bdpm docs/examples/caustics.xml",
         f"element vertex {nv}", "property float x", "property float y", "property float z"]
    if normals:
        h += ["property float nx", "property float ny", "property float nz"]
    h += [f"element face {nf}", "property list uchar int vertex_indices", "end_header"]
    return ("\n".join(h) + "\n").encode("ascii")


def write_binary(path, fmt, end, verts, faces, normals):
    with open(path, "wb") as out:
        out.write(header(fmt, len(verts), len(faces), normals))
        for p in verts:
            out.write(struct.pack(end + "3f", *p))
            if normals:
                out.write(struct.pack(end + "3f", *norm(p)))
        for f in faces:
            out.write(struct.pack(end + "B", len(f)) + struct.pack(end + f"{len(f)}i", *f))


def main():
    v, f = icosphere(3)
    # Outward winding check: the face normal points away from the centre.
    for a, b, c in f:
        pa, pb, pc = v[a], v[b], v[c]
        e1 = [pb[i] - pa[i] for i in range(3)]
        e2 = [pc[i] - pa[i] for i in range(3)]
        n = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
        assert sum(n[i] * pa[i] for i in range(3)) > 0
    write_binary(OUT + "glass-ball.ply", "binary_little_endian", "<", v, f, True)

    with open(OUT + "mirror.ply", "w") as out:
        out.write(header("ascii", 4, 2, False).decode())
        for p in [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]:
            out.write(" ".join(str(x) for x in p) + "\n")
        out.write("3 0 1 2\n3 0 2 3\n")

    ring = [(math.cos(k * math.pi / 3), math.sin(k * math.pi / 3)) for k in range(6)]
    verts = [(x, 0.0, -z) for x, z in ring] + [(x, 1.0, -z) for x, z in ring]
    faces = []
    for k in range(1, 5):
        faces.append((0, k + 1, k))  # bottom, seen from below
        faces.append((6, 6 + k, 7 + k))  # top, seen from above
    for k in range(6):
        j = (k + 1) % 6
        faces += [(k, j, 6 + j), (k, 6 + j, 6 + k)]
    write_binary(OUT + "pedestal.ply", "binary_big_endian", ">", verts, faces, False)


if __name__ == "__main__":
    main()
