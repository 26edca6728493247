"""Trimmed faces from STEP/IGES (OpenCascade) and 3dm (rhino3dm), against
independent references: OpenCascade's face classifier and exact ray/B-rep
intersector, Rhino's own trimmed render meshes, and exact trims of shapes
whose (u, v) trims are known in closed form."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import nurbsray
from nurbsray.io._trims import curve_points, point_distance_to_polys, sample_loop, signed_area, winding_fast

# --------------------------------------------------------------------------- helpers
SIZE = 128  # the issue's image size for the model comparisons


def dense_polys(face, n_per_span=256):
    """Closed polylines through the loops, and a bound on their chord error
    (the distance from the midpoints of a twice-as-dense sampling to them)."""
    polys = [sample_loop(loop, n_per_span) for loop in face.loops]
    finer = [sample_loop(loop, 2 * n_per_span) for loop in face.loops]
    mids = np.vstack([f[1::2] for f in finer])
    chord = float(point_distance_to_polys(polys, mids[:, 0], mids[:, 1]).max())
    return polys, chord


def sample_domain(surface, n, rng):
    (u0, u1), (v0, v1) = surface.domain
    return rng.uniform(u0, u1, n), rng.uniform(v0, v1, n)


# =========================================================================== STEP / IGES
OCC_CASES = ["issue_part", "periodic_bspline_past_period", "periodic_bspline_full_turn_shifted", "cylinder_across_seam",
             "cylinder_past_period", "sphere_band_across_seam", "bspline_past_natural_range",
             "revolved_partial_across_seam", "swept_pipe", "split_at_seams"]


@pytest.fixture(scope="module")
def occ_files(tmp_path_factory):
    """Every OCC case written to STEP and IGES: {(name, ext): path}."""
    from tests.support import occ_parts

    d = tmp_path_factory.mktemp("occ")
    shapes = dict(occ_parts.stiff_faces())
    shapes["issue_part"] = occ_parts.issue_part()
    out = {}
    for name in OCC_CASES:
        for ext in (".step", ".igs"):
            out[name, ext] = occ_parts.write(shapes[name], d / f"{name}{ext}")
    return out


def _occ_faces(path):
    from nurbsray.io import occ
    from tests.support.occ_parts import faces_of

    faces = occ.read_faces(path)
    ref = faces_of(occ.read_shape(path))
    assert len(ref) == len(faces)
    return faces, ref


def _classify(occ_face, u, v, reversed_):
    """BRepClass_FaceClassifier IN / OUT at our (u, v) (u mirrored back on a REVERSED face)."""
    from OCP.BRepClass import BRepClass_FaceClassifier
    from OCP.gp import gp_Pnt2d
    from OCP.TopAbs import TopAbs_FORWARD, TopAbs_IN, TopAbs_ON, TopAbs_OUT
    from OCP.TopoDS import TopoDS

    fw = TopoDS.Face(occ_face.Oriented(TopAbs_FORWARD))
    (u0, u1) = reversed_
    uo = (u0 + u1) - u if u0 is not None else u
    st = [BRepClass_FaceClassifier(fw, gp_Pnt2d(float(a), float(b)), 1e-9).State() for a, b in zip(uo, v)]
    return np.array([s == TopAbs_IN for s in st]), np.array([s in (TopAbs_IN, TopAbs_OUT) for s in st]), TopAbs_ON


@pytest.mark.ocp
@pytest.mark.parametrize("ext", [".step", ".igs"])
@pytest.mark.parametrize("name", OCC_CASES)
def test_occ_loops_against_face_classifier(occ_files, name, ext):
    """The loader's loops (numpy winding of dense samples) classify sampled (u, v)
    of every face exactly as OpenCascade's BRepClass_FaceClassifier does, away
    from the boundary; outer loops run counter-clockwise, holes clockwise."""
    faces, ref = _occ_faces(occ_files[name, ext])
    rng = np.random.default_rng(7)
    checked = 0
    for k, (f, occ_face) in enumerate(zip(faces, ref)):
        assert f.error is None, f"face {k}: {f.error}"
        polys, chord = dense_polys(f)
        for poly, is_outer in zip(polys, f.outer):
            assert (signed_area(poly) > 0) == is_outer, f"face {k}: loop orientation"
        # every loop closes within the face's tolerance
        for loop in f.loops:
            for a, b in zip(loop, loop[1:] + loop[:1]):
                assert np.hypot(*(a[0][-1] - b[0][0])) <= f.tol
        u, v = sample_domain(f.surface, 300, rng)
        (u0, u1), _ = f.surface.domain
        inside, decided, _ = _classify(occ_face, u, v, (u0, u1) if f.reversed else (None, None))
        # away from the boundary by more than the face tolerance and the polylines' chord error
        far = point_distance_to_polys(polys, u, v) > 2 * max(f.tol, chord) + 1e-12
        keep = far & decided
        ours = winding_fast(polys, u[keep], v[keep]) != 0
        assert (ours == inside[keep]).all(), f"face {k}: {np.count_nonzero(ours != inside[keep])} points differ"
        checked += keep.sum()
    assert checked > 0.5 * 300 * len(faces)  # most samples are away from the boundary


@pytest.mark.ocp
@pytest.mark.parametrize("ext", [".step", ".igs"])
@pytest.mark.parametrize("name", OCC_CASES)
def test_occ_contains_against_face_classifier(occ_files, name, ext):
    """``TrimmedSurface.contains`` of every loaded face against BRepClass_FaceClassifier on
    sampled (u, v), away from the boundary by more than the face tolerance."""
    faces, ref = _occ_faces(occ_files[name, ext])
    scene = nurbsray.load(occ_files[name, ext])  # no warning: every face's trims are read
    assert len(scene) == len(faces)
    rng = np.random.default_rng(8)
    for k, (s, f, occ_face) in enumerate(zip(scene, faces, ref)):
        assert isinstance(s, nurbsray.TrimmedSurface)
        polys, chord = dense_polys(f)
        u, v = sample_domain(s.surface, 300, rng)
        (u0, u1), _ = s.domain
        inside, decided, _ = _classify(occ_face, u, v, (u0, u1) if f.reversed else (None, None))
        far = point_distance_to_polys(polys, u, v) > 2 * max(s.tol, chord) + 1e-12
        keep = far & decided
        assert (s.contains(u[keep], v[keep]) == inside[keep]).all(), f"face {k}"


@pytest.mark.ocp
@pytest.mark.parametrize("ext", [".step", ".igs"])
@pytest.mark.parametrize("name", OCC_CASES)
def test_occ_edge_loops_keep_the_whole_domain(occ_files, name, ext):
    """A face whose one loop runs along its domain's edge (the natural boundary left by
    NurbsConvert) keeps its whole domain, so the renderers test none of its roots
    (``TrimData.keeps_domain``). Checked against BRepClass_FaceClassifier: no sampled
    point of such a face's domain, its edges and corners included, is OUT."""
    faces, ref = _occ_faces(occ_files[name, ext])
    scene = nurbsray.load(occ_files[name, ext])
    rng = np.random.default_rng(9)
    flagged = 0
    for k, (s, f, occ_face) in enumerate(zip(scene, faces, ref)):
        if not s._trim.keeps_domain:
            continue
        flagged += 1
        (u0, u1), (v0, v1) = s.domain
        u, v = sample_domain(s.surface, 200, rng)
        # the domain's corners and points along its four edges
        e = np.linspace(0.0, 1.0, 9)
        eu = np.concatenate([u0 + (u1 - u0) * e, np.full(9, u1), u0 + (u1 - u0) * e, np.full(9, u0)])
        ev = np.concatenate([np.full(9, v0), v0 + (v1 - v0) * e, np.full(9, v1), v0 + (v1 - v0) * e])
        # (clipped: u0 + (u1 - u0) * 1.0 may round past u1)
        u, v = np.concatenate([u, np.clip(eu, u0, u1)]), np.concatenate([v, np.clip(ev, v0, v1)])
        inside, decided, _ = _classify(occ_face, u, v, (u0, u1) if f.reversed else (None, None))
        out = decided & ~inside  # OUT (ON counts as kept)
        assert not out.any(), f"face {k}: {np.count_nonzero(out)} points OUT"
        assert s.contains(u, v).all(), f"face {k}"
    if name == "issue_part":
        # most faces of a converted B-rep are bounded by their domain's edges
        assert flagged >= len(scene) // 2, f"{flagged} of {len(scene)} faces"


@pytest.mark.ocp
def test_occ_faces_past_period_and_natural_range_load(occ_files):
    """The two failure cases of the issue (bounds past a periodic surface's period, past a
    surface's natural range) load with every trim read, and the surfaces are the file's
    surfaces: points of the loaded surface lie on OpenCascade's face surface."""
    from OCP.BRep import BRep_Tool
    from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
    from OCP.gp import gp_Pnt

    for name in ("periodic_bspline_past_period", "cylinder_past_period", "bspline_past_natural_range",
                 "cylinder_across_seam", "sphere_band_across_seam"):
        for ext in (".step", ".igs"):
            faces, ref = _occ_faces(occ_files[name, ext])
            for f, occ_face in zip(faces, ref):
                assert f.error is None
                (u0, u1), (v0, v1) = f.surface.domain
                uu, vv = np.meshgrid(np.linspace(u0, u1, 5), np.linspace(v0, v1, 5))
                for q in f.surface.evaluate(uu, vv).reshape(-1, 3):
                    proj = GeomAPI_ProjectPointOnSurf(gp_Pnt(*q), BRep_Tool.Surface_s(occ_face))
                    assert proj.LowerDistance() < 1e-9  # the same surface: rounding only (size ~10)


@pytest.mark.ocp
def test_occ_loader_is_quiet(occ_files, tmp_path, capfd):
    """OpenCascade prints nothing while loading, whether the file is good or broken."""
    from nurbsray.io import occ

    for ext in (".step", ".igs"):
        occ.read_faces(occ_files["issue_part", ext])
    bad = tmp_path / "broken.step"
    text = occ_files["issue_part", ".step"].read_text().splitlines()
    bad.write_text("\n".join(text[: len(text) // 2] + ["#99999=CARTESIAN_POINT('',(0.,0.,;", "ENDSEC;"]) + "\n")
    try:
        occ.read_faces(bad)
    except ValueError:
        pass
    out, err = capfd.readouterr()
    assert "Total number of loaded entities" not in out + err
    assert "ERR StepFile" not in out
    assert out == ""


def _occ_reference(path, camera):
    """IntCurvesFace_ShapeIntersector on every pixel-centre ray of ``camera`` (f64):
    distance to the nearest intersection, inf where none."""
    from nurbsray.benchmarks.cad_part import shape_intersect
    from nurbsray.io import occ

    o, d = camera.rays()
    return shape_intersect(occ.read_shape(path), o.reshape(-1, 3), d.reshape(-1, 3)).reshape(o.shape[:2])


@pytest.mark.ocp
@pytest.mark.parametrize("ext", [".step", ".igs"])
@pytest.mark.parametrize("method", [
    # (the prior map was farther at 3 of 3920 common pixels next to the revolved
    # face's silhouette, up to 0.105 of the diameter, until the certification of
    # silhouette pixels, issue 14)
    "prior-map",
    "martin",
])
def test_occ_part_render_against_shape_intersector(occ_files, ext, method):
    """The issue's part rendered at 128^2 against OpenCascade's exact ray/B-rep
    intersection of the same pixel-centre rays: >= 99.9 % hit/miss agreement,
    depth within 1e-9 of the diameter on common hits."""
    path = occ_files["issue_part", ext]
    scene = nurbsray.load(path)
    cam = scene.default_camera(SIZE, SIZE)
    ref = _occ_reference(path, cam)
    res = nurbsray.render(scene, cam, method=method, tol_px=1e-10, outputs=("t", "status"))
    hit, rhit = np.isfinite(res.t), np.isfinite(ref)
    agree = np.mean(hit == rhit)
    assert agree >= 0.999, f"{agree:.5f} agreement"
    both = hit & rhit
    assert both.sum() > 0.2 * SIZE * SIZE  # the part fills the picture (kept-region bounds)
    # IntCurvesFace_ShapeIntersector misses the nearer of two close roots at a few
    # near-silhouette pixels of the revolved face; where the depths differ, the exact
    # GeomAPI_IntCS on every face + BRepClass_FaceClassifier decides (the nearer of the two
    # OpenCascade answers: a missed root makes a reference farther, never nearer)
    from nurbsray.benchmarks.cad_part import exact_nearest
    from nurbsray.io import occ

    far = both & (np.abs(res.t - ref) > 1e-9 * scene.diameter)
    if far.any():
        o, d = cam.rays()
        ref[far] = np.minimum(ref[far], exact_nearest(occ.read_shape(path), o[far], d[far]))
    assert np.abs(res.t[both] - ref[both]).max() <= 1e-9 * scene.diameter


@pytest.mark.ocp
@pytest.mark.parametrize("ext", [".step", ".igs"])
def test_occ_no_cracks_at_shared_edges(occ_files, ext):
    """Rays aimed at points sampled on shared 3D edges hit one of the two adjacent faces."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    from nurbsray.io import occ
    from tests.support.occ_parts import faces_of

    path = occ_files["issue_part", ext]
    scene = nurbsray.load(path)
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert

    conv = BRepBuilderAPI_NurbsConvert(occ.read_shape(path), True).Shape()
    faces = faces_of(occ.read_shape(path))
    conv_faces = []
    exp = TopExp_Explorer(conv, TopAbs_FACE)
    while exp.More():
        conv_faces.append(exp.Current())
        exp.Next()
    assert len(conv_faces) == len(faces) == len(scene)
    # every edge with the faces it bounds (OCP exposes no edge-to-face map type)
    edges: list = []
    for j, f in enumerate(conv_faces):
        ex = TopExp_Explorer(f, TopAbs_EDGE)
        while ex.More():
            e = ex.Current()
            for rec in edges:
                if rec[0].IsSame(e):
                    rec[1].add(j)
                    break
            else:
                edges.append((e, {j}))
            ex.Next()
    origins, dirs, pairs = [], [], []
    for shape_e, owners in edges:
        e = TopoDS.Edge(shape_e)
        if BRep_Tool.Degenerated_s(e):
            continue
        adj = sorted(owners)
        if len(adj) != 2:
            continue
        c = BRepAdaptor_Curve(e)
        for t in np.linspace(c.FirstParameter(), c.LastParameter(), 9)[1:-1]:
            p = c.Value(float(t))
            p = np.array([p.X(), p.Y(), p.Z()])
            # aim along the mean outward normal of the two faces, from outside
            n = np.zeros(3)
            for j in adj:
                s = scene[j]
                (u0, u1), (v0, v1) = s.domain
                from nurbsray.io.rhino import _Pullback

                pb = _Pullback(s.surface)
                uv, _ = pb.solve(p[None], pb.start(p[None]))
                n += s.normal(uv[0, 0], uv[0, 1])
            if np.linalg.norm(n) < 1e-6:
                continue
            n /= np.linalg.norm(n)
            origins.append(p + 0.5 * n)
            dirs.append(-n)
            pairs.append(adj)
    hits = nurbsray.intersect(scene, np.array(origins), np.array(dirs), method="martin", outputs=("t", "surface"))
    assert len(pairs) > 100
    for k, adj in enumerate(pairs):
        assert hits.surface[k] in adj, f"ray {k} at a shared edge of faces {adj} hit {hits.surface[k]}"


# =========================================================================== 3dm
@pytest.mark.rhino3dm
def test_rhino_exact_trims():
    """Shapes whose (u, v) trims are known exactly: a plane trimmed by a circle (the
    plane's NURBS form is parameterised by its coordinates), a capped cylinder (a seam
    used twice, disk caps) and a sphere (a seam and two singular trims at its poles)."""
    import rhino3dm as rh

    from nurbsray.io import rhino

    plane = rh.Brep.CreateTrimmedPlane(rh.Plane.WorldXY(), rh.Circle(rh.Point3d(1, 2, 0), 0.7).ToNurbsCurve())
    f = rhino.face_trims(plane, 0)
    (u0, u1), (v0, v1) = f.surface.domain
    diag = math.hypot(u1 - u0, v1 - v0)
    # the plane is x, y themselves: every sample of the derived trim lies on the circle
    # to rounding (the pull-back converges to 1e-15 of the domain; radius 0.7 at 1..2)
    pts = np.vstack([c[0] for loop in f.loops for c in loop])
    s = f.surface.evaluate(pts[:, 0], pts[:, 1])
    assert np.abs(np.hypot(s[:, 0] - 1, s[:, 1] - 2) - 0.7).max() < 1e-12
    # and the polyline's chords are within EPS_UV of the diagonal of the pulled-back curve
    sag = 0.7 * (1 - np.cos(np.pi / (len(pts) - 1)))
    assert sag <= rhino.EPS_UV * diag
    assert signed_area(sample_loop(f.loops[0], 2)) == pytest.approx(np.pi * 0.49, rel=4 * rhino.EPS_UV)

    cyl = rh.Brep.CreateFromCylinder(rh.Cylinder(rh.Circle(rh.Point3d(0, 0, 0), 1.0), 2.0), True, True)
    sph = rh.Brep.CreateFromSphere(rh.Sphere(rh.Point3d(0, 0, 0), 1.5))
    for brep, fi in ((cyl, 0), (sph, 0)):
        f = rhino.face_trims(brep, fi)
        assert f.error is None and len(f.loops) == 1
        (u0, u1), (v0, v1) = f.surface.domain
        # the whole domain is kept: the loop is its boundary, counter-clockwise
        # (seams on both sides, pole trims along v0 and v1)
        area = signed_area(sample_loop(f.loops[0], 2))
        assert area == pytest.approx((u1 - u0) * (v1 - v0), rel=1e-12)
        u, v = np.meshgrid(np.linspace(u0, u1, 7)[1:-1], np.linspace(v0, v1, 7)[1:-1])
        assert (winding_fast([sample_loop(f.loops[0], 2)], u, v) == 1).all()
    for fi in (1, 2):  # the caps: unit disks in their planes' coordinates
        f = rhino.face_trims(cyl, fi)
        pts = np.vstack([c[0] for c in f.loops[0]])
        assert np.abs(np.hypot(pts[:, 0], pts[:, 1]) - 1).max() < 1e-12


def _rhino_breps(path):
    import rhino3dm as rh

    f = rh.File3dm.Read(str(path))
    return [o.Geometry for o in f.Objects if isinstance(o.Geometry, rh.Brep)]


def _render_mesh(face):
    import rhino3dm as rh

    m = face.GetMesh(rh.MeshType.Render)
    V = np.array([[p.X, p.Y, p.Z] for p in m.Vertices], dtype=float)
    F = []
    for i in range(len(m.Faces)):
        q = m.Faces[i]
        F.append(q[:3])
        if q[2] != q[3]:
            F.append((q[0], q[2], q[3]))
    return V, np.array(F)


def _boundary_vertices(F):
    from collections import Counter

    cnt = Counter(tuple(sorted(e)) for tri in F for e in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])))
    return np.array(sorted({i for e, c in cnt.items() if c == 1 for i in e}))


@pytest.mark.rhino3dm
def test_mechpart_loops_against_rhino_meshes(shared_scenes):
    """Rhino's trimmed render meshes lie inside the derived loops (every triangle
    centroid, pulled back to the surface, is inside or within the face tolerance of
    a loop), and their boundary vertices, which Rhino puts on the true trims, lie on
    the derived loops: within 5e-6 in (u, v) on 33 of the 41 faces (the mesh
    vertices are float32: 6e-7 relative, coordinates up to 10), within 1e-2 on all
    (8 faces whose 3D edges are up to 9e-3 from their surfaces, beyond the file's
    1e-3 tolerance, so the edges are not where the 2D trims are)."""
    from nurbsray.io import rhino

    path = shared_scenes / "rhino_v4_MechPartA.3dm"
    faces = rhino.read_faces(path)
    (brep,) = _rhino_breps(path)
    assert len(faces) == len(brep.Faces) == 41
    close = 0
    for k, f in enumerate(faces):
        assert f.error is None
        V, F = _render_mesh(brep.Faces[k])
        polys = [sample_loop(loop, 2) for loop in f.loops]  # degree-1 loops: exact
        pb = rhino._Pullback(f.surface)
        C = V[F].mean(axis=1)
        uv, _ = pb.solve(C, pb.start(C))
        inside = winding_fast(polys, uv[:, 0], uv[:, 1]) != 0
        near = point_distance_to_polys(polys, uv[:, 0], uv[:, 1]) <= f.tol
        assert (inside | near).all(), f"face {k}"
        B = V[_boundary_vertices(F)]
        uv, _ = pb.solve(B, pb.start(B))
        d = point_distance_to_polys(polys, uv[:, 0], uv[:, 1]).max()
        close += d <= 5e-6
        assert d <= 1e-2, f"face {k}: {d}"
    assert close >= 33


@pytest.mark.rhino3dm
@pytest.mark.trimesh
@pytest.mark.embree
@pytest.mark.parametrize("method", [
    # (the prior map lost 19 of 16384 hits next to trim edges, where the map's
    # layers hold only trimmed-away fragments, until a pixel whose candidates all
    # fail runs the certified search, which honours the trims)
    "prior-map",
    "martin",
])
def test_mechpart_render_against_rhino_meshes(shared_scenes, method):
    """MechPartA at 128^2 against a trimesh cast of Rhino's own trimmed render meshes:
    >= 99.9 % hit/miss agreement, and depth within the meshes' own error.

    The meshes' error ``e`` is measured: the largest distance from the meshes to the
    surfaces at triangle centroids and edge midpoints (closest-point Newton), times
    2 for the points between them. A mesh hit is then within ``e / |cos|`` along
    the ray of the surface hit, ``cos`` being the angle between ray and normal; pixels
    where the mesh and the surface are different faces of a crease (within 2 e of
    each other in 3D) count as agreeing."""
    import trimesh

    from nurbsray.io import rhino

    path = shared_scenes / "rhino_v4_MechPartA.3dm"
    scene = nurbsray.load(path)
    faces = rhino.read_faces(path)
    (brep,) = _rhino_breps(path)
    Vs, Fs, err = [], [], 0.0
    off = 0
    for k, f in enumerate(faces):
        V, F = _render_mesh(brep.Faces[k])
        pb = rhino._Pullback(f.surface)
        probe = np.vstack([V[F].mean(axis=1), 0.5 * (V[F[:, 0]] + V[F[:, 1]])])
        _, res = pb.solve(probe, pb.start(probe))
        err = max(err, float(res.max()))
        Vs.append(V)
        Fs.append(F + off)
        off += len(V)
    e = 2 * err
    mesh = trimesh.Trimesh(np.vstack(Vs), np.vstack(Fs), process=False)
    cam = scene.default_camera(SIZE, SIZE)
    o, d = cam.rays()
    o, d = o.reshape(-1, 3), d.reshape(-1, 3)
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    loc, idx_ray, _ = RayMeshIntersector(mesh).intersects_location(o, d, multiple_hits=False)
    tm = np.full(len(o), np.inf)
    tm[idx_ray] = np.einsum("ij,ij->i", loc - o[idx_ray], d[idx_ray])
    res = nurbsray.render(scene, cam, method=method, tol_px=1e-10, outputs=("t", "normal"))
    t = res.t.reshape(-1)
    hit, mhit = np.isfinite(t), np.isfinite(tm)
    agree = np.mean(hit == mhit)
    assert agree >= 0.999, f"{agree:.5f}"
    both = hit & mhit
    cos = np.abs(np.einsum("ij,ij->i", res.normal.reshape(-1, 3)[both], d[both]))
    ok = np.abs(t[both] - tm[both]) <= e / np.maximum(cos, 1e-3)
    assert ok.mean() >= 0.999, f"{ok.mean():.5f} of common hits within the mesh error {e:.2e}"


@pytest.mark.rhino3dm
def test_human_head_trims_and_render(shared_scenes):
    """The human head (no render meshes): every face's trims are derived; the core's
    ``contains`` agrees with the numpy winding number of the loops on sampled surface
    points away from the loops, and the head renders with both methods agreeing."""
    path = shared_scenes / "rhino_v3_HumanHead1.3dm"
    scene = nurbsray.load(path)  # no warning: every face is trimmed
    assert len(scene) == 23
    rng = np.random.default_rng(3)
    for k, s in enumerate(scene):
        assert isinstance(s, nurbsray.TrimmedSurface)
        loops = [[(c.points, c.knots, c.degree, c.weights) for c in loop] for loop in s.loops]
        polys = [sample_loop(loop, 2) for loop in loops]
        u, v = sample_domain(s.surface, 2000, rng)
        far = point_distance_to_polys(polys, u, v) > 2 * s.tol
        ref = winding_fast(polys, u[far], v[far]) != 0
        assert (s.contains(u[far], v[far]) == ref).all(), f"face {k}"
    cam = scene.default_camera(SIZE, SIZE)
    a = nurbsray.render(scene, cam, method="prior-map", tol_px=1e-9, outputs=("t", "surface"))
    b = nurbsray.render(scene, cam, method="martin", tol_px=1e-9, outputs=("t", "surface"))
    ha, hb = np.isfinite(a.t), np.isfinite(b.t)
    assert ha.mean() > 0.1  # the head fills a fair part of the view (19 % at 128^2): not vacuous
    assert np.mean(ha == hb) >= 0.999
    both = ha & hb
    assert np.median(np.abs(a.t[both] - b.t[both])) <= 1e-9 * scene.diameter


@pytest.mark.rhino3dm
def test_rhino_derived_loops_close_and_orient(shared_scenes):
    """Every face of both shared models gets its trims; the loops close within their
    tolerance and run the way their Rhino loop type says (outer counter-clockwise)."""
    from nurbsray.io import rhino

    for name, n in (("rhino_v4_MechPartA.3dm", 41), ("rhino_v3_HumanHead1.3dm", 23)):
        faces = rhino.read_faces(shared_scenes / name)
        assert len(faces) == n and all(f.error is None for f in faces)
        for f in faces:
            for loop, outer in zip(f.loops, f.outer):
                assert (signed_area(sample_loop(loop, 2)) > 0) == outer
                for a, b in zip(loop, loop[1:] + loop[:1]):
                    assert np.hypot(*(a[0][-1] - b[0][0])) <= f.tol


# =========================================================================== unreadable trims
@pytest.mark.ocp
def test_occ_unreadable_trims_render_untrimmed_and_warn_once(occ_files, monkeypatch):
    """A face whose trims cannot be read is drawn untrimmed (its Surface alone), counted,
    and ``load`` warns once for the file."""
    from nurbsray.io import occ

    real = occ.curve_from_bspline2d
    calls = {"n": 0}

    def flaky(bs):
        calls["n"] += 1
        if calls["n"] in (1, 40):  # the first edge of two different faces
            raise RuntimeError("unreadable pcurve")
        return real(bs)

    monkeypatch.setattr(occ, "curve_from_bspline2d", flaky)
    with pytest.warns(UserWarning, match=r"2 trimmed faces rendered untrimmed") as rec:
        scene = nurbsray.load(occ_files["issue_part", ".step"])
    assert len([w for w in rec if "untrimmed" in str(w.message)]) == 1
    plain = [s for s in scene if not isinstance(s, nurbsray.TrimmedSurface)]
    assert len(plain) == 2 and all(isinstance(s, nurbsray.Surface) for s in plain)


@pytest.mark.rhino3dm
def test_rhino_unreadable_trims_render_untrimmed_and_warn_once(shared_scenes, monkeypatch):
    """The same for a 3dm file: faces whose trims cannot be derived are drawn whole."""
    from nurbsray.io import rhino

    real = rhino._derive_loops
    seen = {"n": 0}

    def flaky(brep, face, ns, surface):
        seen["n"] += 1
        if seen["n"] <= 3:
            raise ValueError("cannot derive")
        return real(brep, face, ns, surface)

    monkeypatch.setattr(rhino, "_derive_loops", flaky)
    with pytest.warns(UserWarning, match=r"3 trimmed faces rendered untrimmed") as rec:
        scene = nurbsray.load(shared_scenes / "rhino_v4_MechPartA.3dm")
    assert len([w for w in rec if "untrimmed" in str(w.message)]) == 1
    assert [isinstance(s, nurbsray.TrimmedSurface) for s in scene][:4] == [False, False, False, True]
