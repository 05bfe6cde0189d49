"""Road network of the synthetic town: a grid of junctions.

Two-way roads (one 3.5 m lane per direction, right-hand traffic) join
junctions ``spacing`` metres apart; 3 m sidewalks line every road; blocks
between roads hold buildings, trees and street lamps. Each junction is
signalised (traffic lights), stop-controlled or free. The ground is a tag
raster (0.1 m cells) of Road 7, RoadLines 6, Sidewalk 8, Terrain 22 and
stop lines (tag 27, shown as RoadLines 6 except near the ego).
"""
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from .geometry import BoxSet, Polyline

ROAD, ROADLINE, SIDEWALK, TERRAIN, STOPLINE = 7, 6, 8, 22, 27
BUILDING, POLE, TRAFFIC_LIGHT, TRAFFIC_SIGN, VEGETATION = 1, 5, 18, 12, 9
#: CARLA RoadOption values
LEFT, RIGHT, STRAIGHT, LANEFOLLOW = 1, 2, 3, 4
_DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # east, south, west, north


@dataclass
class Approach:
    """One lane entering a junction, with what controls it.

    Attributes:
        node: junction (i, j). direction: unit travel vector (world).
        stop_point: world [2] point on the stop line at the lane centre.
        control: 'light', 'stop' or 'none'. box: index of the light head
            or stop-sign plate in the map's boxes (-1 if none).
    """
    node: Tuple[int, int]
    direction: Tuple[int, int]
    stop_point: np.ndarray
    control: str
    box: int = -1


@dataclass
class RoadMap:
    """The static town.

    Args:
        rng: random generator (layout). size: junctions per side.
        spacing: metres between junctions. lane_width, sidewalk: metres.
    """
    rng: np.random.Generator
    size: int = 4
    spacing: float = 60.0
    lane_width: float = 3.5
    sidewalk: float = 3.0
    resolution: float = 0.1
    margin: float = 40.0
    control: Dict[Tuple[int, int], str] = field(default_factory=dict)
    approaches: Dict[Tuple, Approach] = field(default_factory=dict)

    def __post_init__(self) -> None:
        #: distance from a junction centre to its stop lines
        self.junction_half = self.lane_width + 1.5
        self.origin = -self.margin
        extent = (self.size - 1) * self.spacing + 2 * self.margin
        cells = int(round(extent / self.resolution))
        self.raster = np.full((cells, cells), TERRAIN, np.uint8)  # [y, x]
        for node in self.nodes():
            self.control[node] = str(self.rng.choice(
                ['light', 'stop', 'none'], p=[0.5, 0.3, 0.2]))
        rows: List[tuple] = []
        self._paint_roads()
        self._place_controls(rows)
        self._place_blocks(rows)
        self.boxes = BoxSet.from_rows(rows)

    # -- topology ------------------------------------------------------
    def nodes(self):
        return [(i, j) for i in range(self.size) for j in range(self.size)]

    def node_xy(self, node) -> np.ndarray:
        return np.array(node, np.float64) * self.spacing

    def neighbours(self, node) -> List[Tuple[int, int]]:
        out = []
        for dx, dy in _DIRS:
            i, j = node[0] + dx, node[1] + dy
            if 0 <= i < self.size and 0 <= j < self.size:
                out.append((i, j))
        return out

    def lane_offset(self, direction) -> np.ndarray:
        """Lane centre offset (to the right of travel) for a direction."""
        d = np.asarray(direction, np.float64)
        return np.array([-d[1], d[0]]) * self.lane_width / 2

    # -- painting ------------------------------------------------------
    def _cells(self, lo: float, hi: float) -> slice:
        a = int(round((lo - self.origin) / self.resolution))
        b = int(round((hi - self.origin) / self.resolution))
        return slice(max(a, 0), max(b, 0))

    def _paint_band(self, axis: int, centre: float, lo: float, hi: float,
                    along: Tuple[float, float], value: int, dash=None):
        """Paint ``value`` where the cross-road offset is in [lo, hi)."""
        across = self._cells(centre + lo, centre + hi)
        along_cells = self._cells(*along)
        if axis == 0:  # road along x: rows (y) across
            view = self.raster[across, along_cells]
        else:
            view = self.raster[along_cells, across].T
        if dash is None:
            view[...] = value
        else:  # dashed along the road: ``dash`` metres on, ``dash`` off
            n = view.shape[1]
            on = (np.arange(n) * self.resolution // dash) % 2 == 0
            view[:, on] = value

    def _paint_roads(self) -> None:
        lo_end = -self.margin
        hi_end = (self.size - 1) * self.spacing + self.margin
        half, walk = self.lane_width, self.lane_width + self.sidewalk
        for k in range(self.size):
            c = k * self.spacing
            for axis in (0, 1):
                self._paint_band(axis, c, -walk, walk, (lo_end, hi_end),
                                 SIDEWALK)
        for k in range(self.size):
            c = k * self.spacing
            for axis in (0, 1):
                self._paint_band(axis, c, -half, half, (lo_end, hi_end), ROAD)
        for k in range(self.size):  # centre lines, not inside junctions
            c = k * self.spacing
            for axis in (0, 1):
                for m in range(-1, self.size):
                    a = m * self.spacing + self.junction_half
                    b = (m + 1) * self.spacing - self.junction_half
                    self._paint_band(axis, c, -0.08, 0.08,
                                     (max(a, lo_end), min(b, hi_end)),
                                     ROADLINE, dash=3.0)

    def _place_controls(self, rows: List[tuple]) -> None:
        """Stop lines, traffic lights and stop signs at every approach."""
        for node in self.nodes():
            centre = self.node_xy(node)
            for prev in self.neighbours(node):
                d = np.sign(centre - self.node_xy(prev)).astype(int)
                direction = (int(d[0]), int(d[1]))
                right = self.lane_offset(direction) * 2 / self.lane_width
                stop = centre - d * self.junction_half + right * (
                    self.lane_width / 2)
                control = self.control[node]
                approach = Approach(node, direction, stop, control)
                self.approaches[(node, direction)] = approach
                if control == 'none':
                    continue
                post = stop + right * (self.lane_width / 2 + 1.2)
                yaw = float(np.arctan2(-d[1], -d[0]))  # faces the traffic
                rows.append((*post, 2.0, yaw, 0.08, 0.08, 2.0, POLE,
                             90, 90, 90))
                approach.box = len(rows)
                if control == 'light':
                    rows.append((*post, 4.4, yaw, 0.2, 0.2, 0.45,
                                 TRAFFIC_LIGHT, 30, 30, 30))
                else:
                    rows.append((*post, 2.55, yaw, 0.03, 0.38, 0.38,
                                 TRAFFIC_SIGN, 200, 20, 20))
                    line = stop - d * 0.2
                    self._paint_stop_line(line, d)

    def _paint_stop_line(self, centre: np.ndarray, d: np.ndarray) -> None:
        half_w = self.lane_width / 2
        across = np.abs(np.array([-d[1], d[0]])) * half_w + np.abs(d) * 0.2
        xs = self._cells(centre[0] - across[0], centre[0] + across[0])
        ys = self._cells(centre[1] - across[1], centre[1] + across[1])
        self.raster[ys, xs] = STOPLINE

    def _place_blocks(self, rows: List[tuple]) -> None:
        """Buildings along the edges of every block, lamps and trees."""
        edge = self.lane_width + self.sidewalk
        for bi in range(-1, self.size):
            for bj in range(-1, self.size):
                x0 = bi * self.spacing + edge
                x1 = min((bi + 1) * self.spacing - edge,
                         (self.size - 1) * self.spacing + self.margin)
                y0 = bj * self.spacing + edge
                y1 = min((bj + 1) * self.spacing - edge,
                         (self.size - 1) * self.spacing + self.margin)
                x0, y0 = max(x0, -self.margin), max(y0, -self.margin)
                self._block(rows, x0, x1, y0, y1)

    def _block(self, rows, x0, x1, y0, y1) -> None:
        rng = self.rng
        for side in range(4):
            horizontal = side in (0, 2)
            lo, hi = (x0, x1) if horizontal else (y0, y1)
            pos = lo + rng.uniform(0.5, 3.0)
            while pos < hi - 6.0:
                front = min(rng.uniform(10.0, 22.0), hi - pos)
                depth = rng.uniform(8.0, 14.0)
                height = rng.uniform(6.0, 26.0)
                setback = rng.uniform(1.0, 3.0)
                centre_along = pos + front / 2
                if side == 0:
                    cx, cy = centre_along, y0 + setback + depth / 2
                elif side == 2:
                    cx, cy = centre_along, y1 - setback - depth / 2
                elif side == 1:
                    cx, cy = x0 + setback + depth / 2, centre_along
                else:
                    cx, cy = x1 - setback - depth / 2, centre_along
                hx, hy = (front / 2, depth / 2) if horizontal else (
                    depth / 2, front / 2)
                grey = int(rng.integers(90, 200))
                tint = rng.integers(-25, 26, 3)
                colour = np.clip(grey + tint, 0, 255)
                rows.append((cx, cy, height / 2, 0.0, hx, hy, height / 2,
                             BUILDING, *colour))
                pos += front + rng.uniform(2.0, 6.0)
            if rng.random() < 0.5:  # a tree on the block corner
                tx, ty = ((x0 + 0.8, y0 + 0.8) if side % 2 else
                          (x1 - 0.8, y1 - 0.8))
                rows.append((tx, ty, 2.5, 0.0, 0.7, 0.7, 2.5, VEGETATION,
                             60, 110, 40))

    # -- routes --------------------------------------------------------
    def random_route(self, rng: np.random.Generator,
                     min_length: float) -> Polyline:
        """A random drive along lanes, turning at junctions.

        Returns a dense polyline (0.5 m) with RoadOptions: LANEFOLLOW on
        roads, LEFT / RIGHT / STRAIGHT inside junctions.
        """
        node = tuple(int(v) for v in rng.integers(0, self.size, 2))
        prev = self.neighbours(node)[rng.integers(len(self.neighbours(node)))]
        pts, opts = [], []
        start = True
        length = 0.0
        while length < min_length:
            choices = [n for n in self.neighbours(node) if n != prev]
            nxt = choices[rng.integers(len(choices))]
            d_in = np.sign(self.node_xy(node) - self.node_xy(prev))
            d_out = np.sign(self.node_xy(nxt) - self.node_xy(node))
            seg_start = self.node_xy(prev) + d_in * self.junction_half
            seg_end = self.node_xy(node) - d_in * self.junction_half
            off_in, off_out = self.lane_offset(d_in), self.lane_offset(d_out)
            a = seg_start + off_in
            if start:  # begin part-way along the first road
                a = a + d_in * rng.uniform(0.0, 0.3) * self.spacing
                start = False
            b = seg_end + off_in
            road = np.linspace(a, b, max(int(np.hypot(*(b - a)) / 0.5), 2))
            pts.extend(road[:-1])
            opts.extend([LANEFOLLOW] * (len(road) - 1))
            exit_pt = self.node_xy(node) + d_out * self.junction_half + off_out
            turn = d_in[0] * d_out[1] - d_in[1] * d_out[0]
            option = STRAIGHT if turn == 0 else (RIGHT if turn > 0 else LEFT)
            if turn == 0:
                control = b + (exit_pt - b) / 2
            else:  # corner of the two lane lines
                control = b + d_in * np.dot(exit_pt - b, d_in)
            t = np.linspace(0, 1, 16)[:, None]
            curve = (1 - t)**2 * b + 2 * (1 - t) * t * control + t**2 * exit_pt
            pts.extend(curve[:-1])
            opts.extend([option] * (len(curve) - 1))
            length += np.hypot(*(b - a)) + np.hypot(*(exit_pt - b))
            prev, node = node, nxt
        pts.append(exit_pt)
        opts.append(LANEFOLLOW)
        return Polyline(np.array(pts), np.array(opts)).resample(0.5)

    def approach_ahead(self, pos: np.ndarray,
                       heading: float) -> Optional[Approach]:
        """The junction approach a vehicle at ``pos`` heading ``heading``
        drives towards (before its stop line), or None."""
        k = int(np.round(heading / (np.pi / 2))) % 4
        d = np.array(_DIRS[k], np.float64)
        axis = 0 if d[0] else 1
        along, cross = pos[axis] * d[axis], pos[1 - axis]
        j = int(np.round(cross / self.spacing))
        if abs(cross - j * self.spacing) > self.lane_width or not (
                0 <= j < self.size):
            return None
        best, best_dist = None, np.inf
        for i in range(self.size):
            stop_along = (i * self.spacing) * d[axis] - self.junction_half
            dist = stop_along - along
            node = (i, j) if axis == 0 else (j, i)
            key = (node, _DIRS[k])
            if 0.0 <= dist < best_dist and key in self.approaches:
                best, best_dist = self.approaches[key], dist
        return best

    def ground_tags(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Raster tags at world points (Terrain outside the map)."""
        ix = np.floor((x - self.origin) / self.resolution).astype(np.int64)
        iy = np.floor((y - self.origin) / self.resolution).astype(np.int64)
        n = self.raster.shape[0]
        inside = (ix >= 0) & (ix < n) & (iy >= 0) & (iy < n)
        out = np.full(x.shape, TERRAIN, np.uint8)
        out[inside] = self.raster[iy[inside], ix[inside]]
        return out
