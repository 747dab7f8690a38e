"""Support-polygon geometry: the convex support polygon of floor points, its area, the signed
distance of the centre of gravity to its boundary, and a cache that keeps the polygon while its
points stay put (:class:`SupportCache`).

Pure-Python geometry: with the handful of contact points of one step (8 when both soles are
flat), float arithmetic on lists is several times faster than numpy calls or
``scipy.spatial.ConvexHull`` (~30 us per call); the tests compare both.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

DEFAULT_SUPPORT_BUFFER_M = 0.01  # half-width of the square around a degenerate support point
SUPPORT_REUSE_TOLERANCE_M = 1e-4  # contact points moving less than this keep the last support polygon
_DEGENERATE_AREA_M2 = 1e-8
_MIN_BUFFER_M = 1e-6

Point = tuple[float, float]


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon on the floor: counter-clockwise vertices and area."""

    vertices: tuple[Point, ...]
    area_m2: float
    # (x0, y0, ex, ey, |e|) per edge, computed once: a polygon is reused over many steps
    _edge_terms: tuple[tuple[float, float, float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        terms = []
        for (x0, y0), (x1, y1) in self.edges():
            ex, ey = x1 - x0, y1 - y0
            terms.append((x0, y0, ex, ey, math.hypot(ex, ey)))
        object.__setattr__(self, "_edge_terms", tuple(terms))

    def edges(self) -> Iterator[tuple[Point, Point]]:
        """The (start, end) vertex pairs of the counter-clockwise edges."""
        v = self.vertices
        return zip(v, v[1:] + v[:1])

    def margin(self, x: float, y: float) -> float:
        """Signed distance of the point (x, y) to the polygon boundary: positive inside, negative outside."""
        nearest = math.inf
        for x0, y0, ex, ey, length in self._edge_terms:
            distance = (ex * (y - y0) - ey * (x - x0)) / length  # to the edge's line, + on its left
            if distance < nearest:
                nearest = distance
        if nearest >= 0.0:
            return nearest
        return -min(_segment_distance(x, y, a, b) for a, b in self.edges())


def _segment_distance(x: float, y: float, a: Point, b: Point) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    rx, ry = x - a[0], y - a[1]
    t = min(1.0, max(0.0, (rx * ex + ry * ey) / (ex * ex + ey * ey)))
    return math.hypot(rx - t * ex, ry - t * ey)


def _half_hull(points: list[Point]) -> list[Point]:
    """One monotone chain: drops every point that does not make a strict left turn."""
    chain: list[Point] = []
    for p in points:
        px, py = p
        while len(chain) >= 2:
            (ox, oy), (ax, ay) = chain[-2], chain[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0.0:  # exact sign: no tolerance, which
                break  # would drop the wrong one of three nearly collinear points
            chain.pop()
        chain.append(p)
    return chain


def convex_hull(points: list[Point]) -> list[Point]:
    """Counter-clockwise hull vertices (Andrew's monotone chain); collinear and repeated points are
    dropped, so one or two distinct (or only collinear) points give fewer than three vertices."""
    pts = sorted(points)
    if len(pts) < 3:
        return pts
    return _half_hull(pts)[:-1] + _half_hull(pts[::-1])[:-1]


def polygon_area(vertices: list[Point] | tuple[Point, ...]) -> float:
    """Shoelace area of counter-clockwise vertices."""
    twice = 0.0
    for (x0, y0), (x1, y1) in zip(vertices, vertices[1:] + vertices[:1]):
        twice += x0 * y1 - x1 * y0
    return 0.5 * twice


_BUFFER_CORNERS = ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))


def support_polygon(points_xy: list[Point], buffer_m: float = DEFAULT_SUPPORT_BUFFER_M) -> SupportPolygon | None:
    """Convex hull of floor contact points (``None`` without points). Degenerate sets (one or two
    distinct points, collinear points) get a square of half-width ``buffer_m`` around each point."""
    if not points_xy:
        return None
    vertices = convex_hull(points_xy)
    area = polygon_area(vertices) if len(vertices) >= 3 else 0.0
    if area <= _DEGENERATE_AREA_M2:
        b = max(buffer_m, _MIN_BUFFER_M)
        vertices = convex_hull([(x + b * cx, y + b * cy) for x, y in points_xy for cx, cy in _BUFFER_CORNERS])
        area = polygon_area(vertices)
    return SupportPolygon(tuple(vertices), area)


class SupportCache:
    """The support polygon of the current contacts, rebuilt only when a contact point moved by
    more than ``tolerance_m`` from the points it was built from (or the contact count changed):
    in stance the sole corners stay put, so the hull is reused (error below the tolerance)."""

    def __init__(self, buffer_m: float, tolerance_m: float = SUPPORT_REUSE_TOLERANCE_M) -> None:
        self.buffer_m = buffer_m
        self.tolerance_m = tolerance_m
        self._points: list[Point] = []  # the points the polygon was built from
        self._last: list[Point] | None = None  # the points of the last call
        self._polygon: SupportPolygon | None = None

    def clear(self) -> None:
        """Forget the polygon (at the start of an episode)."""
        self._points, self._last, self._polygon = [], None, None

    def polygon(self, points: list[Point]) -> SupportPolygon | None:
        """The support polygon of these contact points (``None`` without points)."""
        # Equal to the last call's points (the footprints were reused as they were): that call
        # kept or rebuilt the polygon so that these points match it, so the answer is the same.
        if points == self._last and self.tolerance_m >= 0.0:
            return self._polygon
        self._last = points
        if not self._same(points):
            self._points = points
            self._polygon = support_polygon(points, self.buffer_m)
        return self._polygon

    def _same(self, points: list[Point]) -> bool:
        tol = self.tolerance_m
        return len(points) == len(self._points) and all(
            abs(x0 - x1) <= tol and abs(y0 - y1) <= tol for (x0, y0), (x1, y1) in zip(points, self._points))
