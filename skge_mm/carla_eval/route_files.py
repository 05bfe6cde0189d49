"""Leaderboard route XMLs of either generation: read, split, convert.

A route-parallel run splits the route file into one file per server
(routes dealt by length, longest first, to the least loaded part; each
part keeps the file order); ``--agent native`` on a leaderboard-1.0 route
file runs its leaderboard-2 copy (docs/carla.md#run-script). Lengths and
keypoints are world metres.
"""
import copy
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import List, Sequence, Tuple

from skge_mm.utils.atomic_write import atomic_write
from .errors import CarlaRunError


@dataclass
class RouteFile:
    """A leaderboard route XML.

    Attributes:
        path: the file. generation: ``lb1`` (``<waypoint>`` keypoints) or
            ``lb2`` (``<waypoints><position>`` and ``<scenarios>``).
        root: the parsed ``<routes>`` element.
        routes: the ``<route>`` elements, file order.
        ids: their ``id`` attributes (unique).
    """

    path: str
    generation: str
    root: ET.Element
    routes: List[ET.Element]
    ids: List[str]

    def keypoints(self, index: int) -> List[Tuple[float, float, float]]:
        """Route ``index``'s keypoints, world x, y, z (m)."""
        route = self.routes[index]
        if self.generation == 'lb2':
            holder = route.find('waypoints')
            elems = [] if holder is None else holder.iter('position')
        else:
            elems = route.iter('waypoint')
        return [(float(e.get('x', 0)), float(e.get('y', 0)),
                 float(e.get('z', 0))) for e in elems]

    def length(self, index: int) -> float:
        """Polyline length through the keypoints, m (the leaderboard's
        ``meta.route_length``)."""
        points = self.keypoints(index)
        return sum(math.dist(a, b) for a, b in zip(points, points[1:]))


def read_routes(path: str) -> RouteFile:
    """Parse and check a route XML of either generation.

    Raises:
        CarlaRunError: unreadable, not XML, no routes, a route without an
            ``id`` or keypoints, two routes with one ``id``, or both
            generations mixed.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise CarlaRunError(path, f'not a readable route XML ({err})'
                            ) from None
    routes = list(root.iter('route'))
    if not routes:
        raise CarlaRunError(path, 'no <route> element')
    ids, kinds = [], set()
    for i, route in enumerate(routes):
        route_id = route.get('id')
        if route_id is None:
            raise CarlaRunError(path, f'route #{i}: attribute id is missing')
        if route_id in ids:
            raise CarlaRunError(path, f'route id {route_id!r} appears twice')
        ids.append(route_id)
        if route.find('waypoints') is not None:
            kinds.add('lb2')
        elif route.find('waypoint') is not None:
            kinds.add('lb1')
        else:
            raise CarlaRunError(path, f'route {route_id}: no keypoints '
                                '(<waypoint> or <waypoints><position>)')
    if len(kinds) > 1:
        raise CarlaRunError(path, 'mixes leaderboard-1.0 <waypoint> routes '
                            'and leaderboard-2 <waypoints> routes')
    return RouteFile(path, kinds.pop(), root, routes, ids)


def split_routes(routes: RouteFile, parts: int) -> List[List[int]]:
    """Route indices per part, balanced by route length.

    Longest route first, each to the part with the least length so far
    (ties: the lower part); every part lists its routes in file order.
    Deterministic, so a resumed run gets the same parts.
    """
    if not 1 <= parts <= len(routes.routes):
        raise CarlaRunError(routes.path, f'cannot split {len(routes.routes)}'
                            f' routes into {parts} parts')
    order = sorted(range(len(routes.routes)),
                   key=lambda i: (-routes.length(i), i))
    load = [0.0] * parts
    out: List[List[int]] = [[] for _ in range(parts)]
    for i in order:
        part = min(range(parts), key=lambda p: (load[p], p))
        out[part].append(i)
        load[part] += routes.length(i)
    return [sorted(indices) for indices in out]


def _xml_bytes(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding='utf-8', xml_declaration=True)


def _write_xml(path: str, root: ET.Element) -> str:
    atomic_write(path, _xml_bytes(root))
    return path


def write_route_subset(routes: RouteFile, indices: Sequence[int],
                       path: str) -> str:
    """A route file with the routes ``indices`` of ``routes`` (verbatim)."""
    root = ET.Element(routes.root.tag, dict(routes.root.attrib))
    for i in indices:
        root.append(copy.deepcopy(routes.routes[i]))
    return _write_xml(path, root)


def to_leaderboard2(routes: RouteFile, path: str) -> str:
    """A leaderboard-1.0 route file in leaderboard 2.x's layout.

    Keeps each route's id, town and keypoints (``<waypoints><position>``)
    and its ``<weather>`` (as 2.x's ``<weathers>``, the same at 0 % and
    100 % of the route); the route gets an empty ``<scenarios/>``: a
    leaderboard-1.0 scenarios JSON has no 2.x counterpart, so only 2.x's
    background traffic remains.
    """
    if routes.generation != 'lb1':
        raise CarlaRunError(routes.path, 'is already a leaderboard-2 file')
    root = ET.Element('routes')
    for route_id, route in zip(routes.ids, routes.routes):
        attrib = {k: v for k, v in route.attrib.items()
                  if k in ('id', 'town')}
        new = ET.SubElement(root, 'route', attrib)
        weather = route.find('weather')
        if weather is not None:
            weathers = ET.SubElement(new, 'weathers')
            for percentage in ('0', '100'):
                ET.SubElement(weathers, 'weather',
                              dict(route_percentage=percentage,
                                   **weather.attrib))
        holder = ET.SubElement(new, 'waypoints')
        for x, y, z in routes.keypoints(routes.ids.index(route_id)):
            ET.SubElement(holder, 'position',
                          dict(x=repr(x), y=repr(y), z=repr(z)))
        ET.SubElement(new, 'scenarios')
    return _write_xml(path, root)


__all__ = ['RouteFile', 'read_routes', 'split_routes', 'write_route_subset',
           'to_leaderboard2']
