"""Reading what the adapter needs from an OpenFOAM case, without OpenFOAM.

- :func:`read_dict`: an OpenFOAM dictionary file (comments, nested
  dictionaries, lists, ``#include``/``#includeEtc``-free ``#include "file"``,
  ``$name`` references to keys of the same file) as nested Python dicts of
  token strings.
- :func:`read_patch_geometry`: the ``patchPoints``/``patchFaces`` files that
  ``createExternalCoupledPatchGeometry`` writes, as face centres and areas.
- :func:`read_poly_patch`: the same from ``constant/<region>/polyMesh``.
- :func:`read_patch_values`: a patch's values from a written field file.
"""

from __future__ import annotations

import os
import re
from typing import Dict, List, Optional, Tuple

import numpy as np


class FoamFormatError(ValueError):
    """A case file the adapter cannot read; the message names the file and why."""


_TOKEN = re.compile(r'"[^"]*"|[{}();\[\]]|[^\s{}();\[\]"]+')


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError as e:
        raise FoamFormatError(f"{path}: cannot read ({e.strerror})") from None


def _tokens(path: str, depth: int = 0) -> List[str]:
    if depth > 8:
        raise FoamFormatError(f"{path}: #include nested more than 8 deep")
    raw = _TOKEN.findall(_strip_comments(_read_text(path)))
    out: List[str] = []
    i = 0
    while i < len(raw):
        t = raw[i]
        if t in ("#include", "#includeIfPresent", "#sinclude") and i + 1 < len(raw):
            name = raw[i + 1].strip('"').replace("<case>", _case_of(path)).replace("<system>",
                                                                                 os.path.join(_case_of(path), "system"))
            inc = name if os.path.isabs(name) else os.path.join(os.path.dirname(path), name)
            if os.path.exists(inc) or t == "#include":
                out.extend(_tokens(inc, depth + 1))
            i += 2
            continue
        if t.startswith("#"):  # other directives (#inputMode, #remove): not needed here
            i += 1
            continue
        out.append(t)
        i += 1
    return out


def _case_of(path: str) -> str:
    d = os.path.dirname(os.path.abspath(path))
    while d != "/" and not os.path.isdir(os.path.join(d, "system")):
        d = os.path.dirname(d)
    return d


def _parse(tokens: List[str], i: int) -> Tuple[dict, int]:
    """Parses entries until the matching ``}`` (or the end); answers (dict, next index)."""
    out: dict = {}
    while i < len(tokens):
        t = tokens[i]
        if t == "}":
            return out, i + 1
        if t == ";":
            i += 1
            continue
        key = t.strip('"')
        i += 1
        if i < len(tokens) and tokens[i] == "{":
            sub, i = _parse(tokens, i + 1)
            if key.startswith("$"):  # `$other;`-style merge of another dict: not needed
                continue
            out[key] = sub
            continue
        value: List[str] = []
        depth = 0
        while i < len(tokens):
            v = tokens[i]
            if v in ("(", "[", "{"):
                depth += 1
            elif v in (")", "]", "}"):
                if depth == 0:
                    break
                depth -= 1
            elif v == ";" and depth == 0:
                i += 1
                break
            value.append(v)
            i += 1
        out[key] = value
    return out, i


def read_dict(path: str) -> dict:
    """The dictionary file at ``path`` (``FoamFile`` header included as a key)."""
    d, _ = _parse(_tokens(path), 0)
    return d


def lookup(d: dict, keys: str, path: str, default=None):
    """``keys`` is slash-separated (``PIMPLE/energyCoupling/iterations``);
    answers the entry (a dict or a token list), ``default`` if absent."""
    cur = d
    for k in keys.split("/"):
        if not isinstance(cur, dict) or k not in cur:
            return default
        cur = cur[k]
    if isinstance(cur, list) and len(cur) == 1 and cur[0].startswith("$"):
        ref = cur[0][1:]
        if ref in d:
            return d[ref]
    return cur


def scalar(d: dict, keys: str, path: str, default: Optional[float] = None) -> float:
    v = lookup(d, keys, path)
    if v is None:
        if default is None:
            raise FoamFormatError(f"{path}: `{keys}` is missing")
        return default
    try:
        return float(v[0] if isinstance(v, list) else v)
    except (ValueError, IndexError, TypeError):
        raise FoamFormatError(f"{path}: `{keys}` is {' '.join(v) if isinstance(v, list) else v!r}, not a number") \
            from None


def word(d: dict, keys: str, path: str, default: Optional[str] = None) -> str:
    v = lookup(d, keys, path)
    if v is None or (isinstance(v, list) and not v):
        if default is None:
            raise FoamFormatError(f"{path}: `{keys}` is missing")
        return default
    if isinstance(v, dict):
        raise FoamFormatError(f"{path}: `{keys}` is a dictionary, not a word")
    return v[0].strip('"')


def words(v) -> List[str]:
    """The words of a list entry such as ``(a b c)``."""
    if not isinstance(v, list):
        return []
    return [t.strip('"') for t in v if t not in ("(", ")")]


# --- lists of points and faces ----------------------------------------------------------------

_NUM = r"[-+0-9.eE]+"


def _list_body(text: str, path: str) -> Tuple[int, str]:
    """(count, the text between the list's outer parentheses)."""
    text = _strip_comments(text)
    hdr = text.find("FoamFile")
    if hdr >= 0:
        text = text[text.index("}", hdr) + 1:]
    m = re.search(r"(\d+)\s*\(", text)
    if not m:
        raise FoamFormatError(f"{path}: no `N ( ... )` list found")
    n = int(m.group(1))
    end = text.rfind(")")
    return n, text[m.end():end]


def read_points(path: str) -> np.ndarray:
    n, body = _list_body(_read_text(path), path)
    vals = re.findall(rf"\(\s*({_NUM})\s+({_NUM})\s+({_NUM})\s*\)", body)
    if len(vals) != n:
        raise FoamFormatError(f"{path}: the header says {n} points, the list has {len(vals)}")
    return np.array(vals, dtype=np.float64).reshape(n, 3)


def read_faces(path: str) -> List[List[int]]:
    n, body = _list_body(_read_text(path), path)
    faces = [[int(x) for x in m.group(2).split()] for m in re.finditer(r"(\d+)\s*\(([\d\s]*)\)", body)]
    if len(faces) != n:
        raise FoamFormatError(f"{path}: the header says {n} faces, the list has {len(faces)}")
    for k, f in enumerate(faces):
        if len(f) < 3:
            raise FoamFormatError(f"{path}: face {k} has {len(f)} points (at least 3 needed)")
    return faces


def face_centres_areas(points: np.ndarray, faces: List[List[int]], path: str) -> Tuple[np.ndarray, np.ndarray]:
    """Area-weighted centroids [m] and areas [m²] of polygonal faces, as
    OpenFOAM's ``primitiveMesh::makeFaceCentresAndAreas`` computes them:
    triangles fanned from the points' mean."""
    c = np.empty((len(faces), 3))
    a = np.empty(len(faces))
    for k, f in enumerate(faces):
        if max(f) >= len(points) or min(f) < 0:
            raise FoamFormatError(f"{path}: face {k} refers to point {max(f)}, beyond the {len(points)} points")
        p = points[f]
        mid = p.mean(axis=0)
        q = np.roll(p, -1, axis=0)
        tri_n = np.cross(p - mid, q - mid)  # twice each triangle's vector area
        tri_c = (p + q + mid) / 3.0
        vec = tri_n.sum(axis=0)
        nrm = vec / (np.linalg.norm(vec) or 1.0)
        tri_a = tri_n @ nrm
        area = tri_a.sum()
        c[k] = (tri_c * tri_a[:, None]).sum(axis=0) / area if area > 0 else mid
        a[k] = 0.5 * np.linalg.norm(vec)
    return c, a


def read_patch_geometry(folder: str) -> Tuple[np.ndarray, np.ndarray]:
    """Face centres (n, 3) [m] and areas (n,) [m²] from ``folder/patchPoints``
    and ``folder/patchFaces`` (``createExternalCoupledPatchGeometry``)."""
    pts = read_points(os.path.join(folder, "patchPoints"))
    faces = read_faces(os.path.join(folder, "patchFaces"))
    return face_centres_areas(pts, faces, os.path.join(folder, "patchFaces"))


def poly_patches(mesh: str) -> Dict[str, Tuple[int, int]]:
    """Patch name → (nFaces, startFace) of ``mesh/boundary``."""
    path = os.path.join(mesh, "boundary")
    text = _strip_comments(_read_text(path))
    out = {}
    for m in re.finditer(r"([\w.:-]+)\s*\{([^{}]*)\}", text):
        if m.group(1) == "FoamFile":
            continue
        nf = re.search(r"nFaces\s+(\d+)", m.group(2))
        sf = re.search(r"startFace\s+(\d+)", m.group(2))
        if nf and sf:
            out[m.group(1)] = (int(nf.group(1)), int(sf.group(1)))
    return out


def read_poly_patch(mesh: str, patch: str) -> Tuple[np.ndarray, np.ndarray]:
    """Face centres and areas of ``patch`` in the polyMesh folder ``mesh``."""
    patches = poly_patches(mesh)
    if patch not in patches:
        raise FoamFormatError(f"{mesh}/boundary: no patch `{patch}` (patches: {', '.join(sorted(patches))})")
    n, start = patches[patch]
    faces = read_faces(os.path.join(mesh, "faces"))[start:start + n]
    return face_centres_areas(read_points(os.path.join(mesh, "points")), faces, os.path.join(mesh, "faces"))


def read_patch_values(field_file: str, patch: str, n: int) -> np.ndarray:
    """The ``value`` of ``patch`` in a written volScalarField (uniform or
    nonuniform), as n values."""
    text = _strip_comments(_read_text(field_file))
    bf = text.find("boundaryField")
    m = re.search(r"(?<![\w-])" + re.escape(patch) + r"\s*\{", text[bf:]) if bf >= 0 else None
    if not m:
        raise FoamFormatError(f"{field_file}: no patch `{patch}` in boundaryField")
    body = text[bf + m.end():]
    v = re.search(r"(?<![\w])value\s+(uniform\s+(" + _NUM + r")|nonuniform\s+List<scalar>\s*(\d+)\s*\(([^)]*)\))",
                  body)
    if not v:
        raise FoamFormatError(f"{field_file}: patch `{patch}` has no value")
    if v.group(2) is not None:
        return np.full(n, float(v.group(2)))
    vals = np.array(v.group(4).split(), dtype=np.float64)
    if len(vals) != n:
        raise FoamFormatError(f"{field_file}: patch `{patch}` has {len(vals)} values, the mesh {n} faces")
    return vals


def time_folders(case: str) -> List[Tuple[float, str]]:
    """The case's time folders (name parses as a number), sorted by time."""
    out = []
    for name in os.listdir(case):
        try:
            t = float(name)
        except ValueError:
            continue
        if os.path.isdir(os.path.join(case, name)):
            out.append((t, name))
    return sorted(out)
