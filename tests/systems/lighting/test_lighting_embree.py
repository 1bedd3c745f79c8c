"""The Embree scenes the lighting renderer queries: 16-ray packets from numba, and
embreex's single rays as the fallback, both against geometry and against each other."""
import numpy as np
import pytest

pytest.importorskip("embreex")

from designgallery.systems.lighting import _embree  # noqa: E402
from designgallery.systems.lighting._embree import EmbreexScene, PacketScene, embree_scene  # noqa: E402

BACKENDS = [True, False]


def _square():
    """The square [−1, 1]² at z = 1 (two triangles)."""
    V = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float)
    return V, np.array([[0, 1, 2], [0, 2, 3]])


def _rays(n, seed):
    """Rays from below the square, upwards, with where their lines cross z = 1."""
    rng = np.random.default_rng(seed)
    O = np.c_[rng.uniform(-2, 2, (n, 2)), rng.uniform(-1, 0.5, n)]
    D = np.c_[rng.uniform(-1, 1, (n, 2)), rng.uniform(0.2, 1, n)]
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    t = (1 - O[:, 2]) / D[:, 2]
    X = O + t[:, None] * D
    inside = np.abs(X[:, :2]).max(1)
    return O.astype(np.float32), D.astype(np.float32), t, inside


@pytest.mark.parametrize("packets", BACKENDS)
@pytest.mark.parametrize("n", [0, 1, 15, 16, 17, 3000])
def test_queries_match_geometry(packets, n):
    """Counts around the packet width: masked-off lanes must not answer."""
    s = embree_scene(*_square(), packets=packets)
    assert isinstance(s, PacketScene if packets else EmbreexScene)
    O, D, t, inside = _rays(n, n)
    clear = np.abs(inside - 1) > 1e-3                       # not grazing the square's border
    prim, dist = s.intersect(O, D)
    assert prim.shape == dist.shape == (n,)
    hit = inside < 1
    assert np.array_equal((prim >= 0)[clear], hit[clear])
    assert np.allclose(dist[hit & clear], t[hit & clear], rtol=1e-5)
    assert np.isinf(dist[~hit & clear]).all()
    # shadow rays: blocked only where the square lies before the ray's end
    T = (t * np.random.default_rng(1).uniform(0.5, 1.5, n)).astype(np.float32)
    far = np.abs(T - t) > 1e-3 * t
    occ = s.unoccluded(O, D, T)
    assert occ.dtype == np.int32 and occ.shape == (n,)
    want = hit & (t < T)
    assert np.array_equal((occ == 0)[clear & far], want[clear & far])


def test_packets_answer_as_embreex_on_the_demo_room():
    from designgallery.systems.lighting import build_room
    room = build_room()
    V = room.vertices - room.vertices.mean(0)
    ours, theirs = embree_scene(V, room.faces, packets=True), embree_scene(V, room.faces, packets=False)
    rng = np.random.default_rng(7)
    n = 20001
    O = (rng.uniform(-0.45, 0.45, (n, 3)) * np.ptp(V, 0)).astype(np.float32)
    D = rng.normal(size=(n, 3))
    D = (D / np.linalg.norm(D, axis=1, keepdims=True)).astype(np.float32)
    p1, t1 = ours.intersect(O, D)
    p2, t2 = theirs.intersect(O, D)
    assert (p1 >= 0).mean() > 0.5
    assert (p1 == p2).mean() > 0.999                     # a tie at a shared edge may go either way
    same = p1 == p2
    assert np.allclose(t1[same & (p1 >= 0)], t2[same & (p1 >= 0)], rtol=1e-5)
    T = (rng.uniform(0.1, 1.0, n) * np.ptp(V)).astype(np.float32)
    o1, o2 = ours.unoccluded(O, D, T), theirs.unoccluded(O, D, T)
    assert 0.2 < (o1 == 0).mean() < 0.9
    assert ((o1 == 0) == (o2 == 0)).mean() > 0.999


def test_no_packet_library_falls_back_or_says_so(monkeypatch):
    monkeypatch.setattr(_embree, "_candidates", lambda: [])
    _embree._library.cache_clear()
    try:
        assert isinstance(embree_scene(*_square()), EmbreexScene)
        with pytest.raises(RuntimeError, match="no Embree 4 library"):
            embree_scene(*_square(), packets=True)
    finally:
        _embree._library.cache_clear()


@pytest.mark.parametrize("packets", BACKENDS)
def test_hits_are_watertight_along_shared_edges(packets):
    """A camera's rays on a regular grid can run exactly through the edges that a depth
    proxy's grid of triangles shares (fig. 11's photograph): every one must hit."""
    k = np.arange(-8, 9) * 0.25
    X, Y = np.meshgrid(k, k)
    V = np.c_[X.ravel(), Y.ravel(), np.full(X.size, 2.0)]
    i = np.arange(16)[:, None] * 17 + np.arange(16)[None, :]          # quads' lower-left vertices
    F = np.r_[np.c_[i.ravel(), i.ravel() + 1, i.ravel() + 18], np.c_[i.ravel(), i.ravel() + 18, i.ravel() + 17]]
    s = embree_scene(V, F, packets=packets)
    y = np.linspace(-1.9, 1.9, 400)
    Pt = np.r_[np.c_[np.repeat(k[1:-1], len(y)), np.tile(y, 15)],          # along the grid's columns
               np.c_[np.tile(y, 15), np.repeat(k[1:-1], len(y))]]          # and rows
    D = np.c_[Pt, np.full(len(Pt), 2.0)]
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    prim, dist = s.intersect(np.zeros((len(D), 3), np.float32), D.astype(np.float32))
    assert (prim >= 0).all()
    assert np.allclose(dist * D[:, 2], 2.0, rtol=1e-5)


def test_default_scene_answers_alike_from_two_threads_at_once():
    """The renderer queries one scene from its thread pool: concurrent queries must give
    the answers one thread gives (the packet path did not: see _embree's docstring)."""
    import threading
    import trimesh
    m = trimesh.creation.icosphere(subdivisions=4)
    s = embree_scene(m.vertices, m.faces)
    rng = np.random.default_rng(0)
    O = (rng.normal(size=(50_000, 3)) * 3).astype(np.float32)
    D = (-O + rng.normal(size=O.shape) * 0.3).astype(np.float32)
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    T = np.full(len(O), 10, np.float32)
    want_occ, (want_prim, want_t) = s.unoccluded(O, D, T), s.intersect(O, D)
    assert 0 < (want_occ == 0).sum() < len(O)             # both answers occur
    wrong = []

    def work():
        for _ in range(15):
            occ, (prim, t) = s.unoccluded(O, D, T), s.intersect(O, D)
            wrong.append(int((occ != want_occ).sum() + (prim != want_prim).sum() + (t != want_t).sum()))

    threads = [threading.Thread(target=work) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(wrong) == 30 and sum(wrong) == 0, wrong
