"""Pictures of a closed-loop route: a video and a top-down PNG.

The video (MP4, OpenCV's ``mp4v``; 10 frames/s, every second tick) shows
the front camera with the controls and, for the model agent, its predicted
seg, SDC BEV and waypoints; an infraction is written on the frames of the
second after it happens. The PNG is the town from above (0.5 m/px) with
the route (blue), the driven path (green) and every infraction at its
place (red, numbered as in the legend).
"""
import os
import os.path as osp
from typing import List, Optional, Tuple

import cv2
import numpy as np

from ...datasets.synthetic.road_map import ROAD, ROADLINE, SIDEWALK, STOPLINE
from ...structures.infractions import event_note
from .criteria import ROUTE_COMPLETED, ROUTE_COMPLETION

_GROUND = {ROAD: (70, 70, 76), ROADLINE: (200, 200, 190),
           SIDEWALK: (150, 148, 140), STOPLINE: (235, 235, 235)}


def _text(img, text, org, scale=0.45, colour=(255, 255, 255)):
    """``text`` with a 1-pixel black outline. The outline is the same
    1-pixel-thick string drawn at the 8 neighbouring offsets: OpenCV
    advances each glyph by the stroke thickness, so a thicker outline
    string would run wider than the text and look doubled."""
    x, y = org
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            if dx or dy:
                cv2.putText(img, text, (x + dx, y + dy),
                            cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1,
                            cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
                cv2.LINE_AA)


class RouteRecorder:
    """Writes ``<stem>.mp4`` and ``<stem>_topdown.png`` for one route.

    Args:
        stem: output path without extension.
        every: record every ``every``-th tick (2: 10 frames/s).
    """

    def __init__(self, stem: str, every: int = 2) -> None:
        self.stem, self.every = stem, every
        self.writer = None
        self.notes: List[Tuple[float, str]] = []
        self.seen = 0

    def start(self, world, route, agent) -> None:
        os.makedirs(osp.dirname(osp.abspath(self.stem)), exist_ok=True)
        self.world, self.route = world, route
        self.agent = agent

    @property
    def pred(self):
        """The model agent's (prediction, sample) of this tick (its
        ``last_prediction``), or None (baseline agents)."""
        return getattr(self.agent, 'last_prediction', None)

    def _new_events(self, criteria, time: float) -> None:
        events = [e for e in criteria.events()
                  if e.type not in (ROUTE_COMPLETION, ROUTE_COMPLETED)]
        for event in events[self.seen:]:
            self.notes.append((time, event_note(event.type)))
        self.seen = len(events)

    def frame(self, world, rig, agent, control, criteria,
              time: float) -> None:
        self._new_events(criteria, time)
        if world.tick % self.every:
            return
        rgb = getattr(rig, 'last_rgb', None)
        if rgb is None:
            rgb = world.observe(render=True).rgb
        panels = [rgb]
        if self.pred is not None:
            panels += self._model_panels(rgb.shape[0])
        img = np.ascontiguousarray(np.concatenate(panels, 1)[..., ::-1])
        steer, throttle, brake = control
        _text(img, f't {time:6.2f} s  v {world.ego.speed:4.1f} m/s', (8, 18))
        _text(img, f'steer {steer:+.2f} throttle {throttle:.2f} brake '
              f'{brake:.2f}', (8, 38))
        y = 60
        for t, note in self.notes:
            if time - t < 1.0:
                _text(img, f'! {note}', (8, y), 0.6, (60, 60, 255))
                y += 22
        if self.writer is None:
            h, w = img.shape[:2]
            self.writer = cv2.VideoWriter(
                self.stem + '.mp4', cv2.VideoWriter_fourcc(*'mp4v'),
                20.0 / self.every, (w, h))
        self.writer.write(img)

    def _model_panels(self, height: int) -> List[np.ndarray]:
        from ...visualization.prediction_panel import prediction_bev
        from ...visualization.seg_colors import colorize_bev, colorize_scores
        pred, sample = self.pred
        out = []
        if 'pred_seg' in pred:
            seg = colorize_scores(pred.pred_seg.detach().cpu().numpy())
            out.append(cv2.resize(seg, (height, height),
                                  interpolation=cv2.INTER_NEAREST))
            bev = prediction_bev(self.agent.model, pred,
                                 sample['inputs']['depth'])
            if bev is not None:
                img = cv2.resize(colorize_bev(bev.numpy()),
                                 (height, height),
                                 interpolation=cv2.INTER_NEAREST)
                sdc = getattr(self.agent.model, 'sdc', None)
                self._draw_waypoints(img, pred, bev.shape[-1],
                                     getattr(sdc, 'coverage', 64.0))
                out.append(img)
        return [np.ascontiguousarray(p, dtype=np.uint8) for p in out]

    @staticmethod
    def _draw_waypoints(img: np.ndarray, pred, grid: int,
                        coverage: float) -> None:
        """Predicted waypoints (ego frame, +x right, -y forward, metres) on
        the SDC BEV image ``img`` (``grid`` cells covering ``coverage``
        metres, ego at the bottom centre; resized to ``img``)."""
        from ...visualization.ego_projection import ego_to_bev
        h, w = img.shape[:2]
        wps = pred.pred_waypoints.detach().cpu().numpy()
        for col, row in ego_to_bev(wps, grid, coverage):
            u, v = int(col * w / grid), int(row * h / grid)
            cv2.circle(img, (u, v), 4, (255, 255, 255), -1)

    def finish(self, result) -> Optional[str]:
        if self.writer is not None:
            self.writer.release()
        return self.topdown(result)

    def topdown(self, result, px: float = 0.5) -> str:
        """The top-down PNG of the route; returns its path."""
        m = self.world.map
        step = int(round(px / m.resolution))
        tags = m.raster[::step, ::step]
        img = np.full(tags.shape + (3, ), (92, 118, 62), np.uint8)
        for tag, colour in _GROUND.items():
            img[tags == tag] = colour
        boxes = m.boxes
        for c, yaw, half in zip(boxes.centres, boxes.yaws, boxes.half):
            pts = cv2.boxPoints(((float((c[0] - m.origin) / px),
                                  float((c[1] - m.origin) / px)),
                                 (float(2 * half[0] / px),
                                  float(2 * half[1] / px)),
                                 float(np.degrees(yaw))))
            cv2.fillPoly(img, [pts.astype(np.int32)], (120, 110, 100))

        def pix(xy):
            return np.round((np.asarray(xy) - m.origin) / px).astype(
                np.int32)
        cv2.polylines(img, [pix(self.route.points)], False, (60, 120, 255),
                      2)
        if result.path is not None and len(result.path) > 1:
            cv2.polylines(img, [pix(result.path)], False, (40, 220, 60), 2)
        legend = []
        for event in result.events:
            if event.where is None or event.type in (ROUTE_COMPLETION,
                                                     ROUTE_COMPLETED):
                continue
            legend.append(event_note(event.type))
            u, v = pix(event.where)
            cv2.circle(img, (int(u), int(v)), 6, (255, 40, 40), 2)
            _text(img, str(len(legend)), (int(u) + 7, int(v) - 4), 0.5,
                  (255, 80, 80))
        rec = result.record
        lines = [f"{rec['route_id']}: {rec['status']}",
                 'DS {:.2f} RC {:.2f} IP {:.3f}'.format(
                     rec['scores']['score_composed'],
                     rec['scores']['score_route'],
                     rec['scores']['score_penalty'])]
        lines += [f'{i + 1}: {name}' for i, name in enumerate(legend)]
        for i, line in enumerate(lines):
            _text(img, line, (8, 20 + 20 * i), 0.5)
        path = self.stem + '_topdown.png'
        cv2.imwrite(path, img[..., ::-1])
        return path
