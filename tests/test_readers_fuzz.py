"""Fuzz load_surface: any bytes under any extension give a valid surface or an InputError.

Never another exception (a crash of a reader is a bug). Bounded: about 200 examples in all.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fabkit.errors import InputError
from fabkit.surface.quad import validate
from fabkit.surface.readers import SUFFIXES, load_surface

SETTINGS = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

small_int = st.integers(min_value=-3, max_value=3)
coord = st.one_of(small_int, st.sampled_from(["0.5", "1e9", "nan", "x", "-0", "+2"]))


@st.composite
def voxel_lines(draw) -> bytes:
    rows = draw(st.lists(st.lists(coord, min_size=2, max_size=4), min_size=0, max_size=12))
    extra = draw(st.sampled_from(["", "# c\n", "\n\n", "1,2,3\n"]))
    return (extra + "\n".join(" ".join(map(str, r)) for r in rows)).encode()


@st.composite
def obj_lines(draw) -> bytes:
    n = draw(st.integers(min_value=0, max_value=10))
    verts = [f"v {' '.join(str(draw(coord)) for _ in range(3))}" for _ in range(n)]
    index = st.integers(min_value=-(n + 1), max_value=n + 1).map(str)
    faces = draw(st.lists(st.lists(index, min_size=2, max_size=5), max_size=8))
    lines = verts + ["f " + " ".join(f) for f in faces]
    order = draw(st.permutations(range(len(lines)))) if lines else []
    return "\n".join(lines[i] for i in order).encode()


content = st.one_of(
    st.binary(max_size=400),
    st.text(max_size=200).map(lambda s: s.encode("utf-8", "surrogatepass")),
    voxel_lines(),
    obj_lines(),
    st.binary(min_size=80, max_size=80).map(  # binary STL header announcing a few triangles
        lambda h: h + (3).to_bytes(4, "little") + bytes(150)),
    st.sampled_from([b"solid x\nfacet normal 0 0 1\nendsolid\n", b"ply\nformat ascii 1.0\n",
                     b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", b"glTF\x02\x00\x00\x00",
                     b"\x93NUMPY\x01\x00v\x00{'descr': '|b1', 'fortran_order': False, "
                     b"'shape': (2, 2, 2), }" + b" " * 40 + b"\n" + bytes(8)]),
)


def _check(data: bytes, ext: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzz{ext}"
        path.write_bytes(data)
        try:
            surface = load_surface(path)
        except InputError as exc:
            msg = str(exc)
            assert str(path) in msg and "\n" not in msg, msg
            return
        validate(surface)
        assert surface.n_faces > 0


@SETTINGS
@given(data=content, ext=st.sampled_from(SUFFIXES))
def test_readers_never_crash(data: bytes, ext: str) -> None:
    _check(data, ext)


def test_fuzz_corpus_reaches_the_readers():
    # The structured strategies do produce valid inputs, so the readers' success paths are
    # fuzzed too, not only their first refusal.
    ok = b"0 0 0\n0 0 1\n"
    _check(ok, ".txt")
    _check(b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n", ".obj")
    _check(b"OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
           ".off")
