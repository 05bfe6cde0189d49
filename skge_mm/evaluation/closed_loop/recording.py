"""Pictures of a closed-loop route: a video and a top-down PNG.

The video (MP4, OpenCV's ``mp4v``; 10 frames/s, every second tick) shows
the frames of :func:`skge_mm.visualization.drive_frames.drive_frame`: the
front camera with the controls and, for the model agent, its predicted
seg, SDC BEV and waypoints; this module chooses the ticks and notes each
infraction, written on the frames of the second after it happens. The PNG
is the town from above (0.5 m/px) with the route (blue), the driven path
(green) and every infraction at its place (red, numbered as in the
legend).
"""
import os
import os.path as osp
from typing import List, Optional, Tuple

import cv2
import numpy as np

from ...datasets.synthetic.road_map import ROAD, ROADLINE, SIDEWALK, STOPLINE
from ...structures.infractions import event_note
from ...utils.atomic_write import atomic_output
from ...visualization.drive_frames import (drive_frame, outlined_text,
                                           prediction_layers)
from ...visualization.video_writer import VideoSink
from .criteria import ROUTE_COMPLETED, ROUTE_COMPLETION

_GROUND = {ROAD: (70, 70, 76), ROADLINE: (200, 200, 190),
           SIDEWALK: (150, 148, 140), STOPLINE: (235, 235, 235)}


class RouteRecorder:
    """Writes ``<stem>.mp4`` and ``<stem>_topdown.png`` for one route.

    Args:
        stem: output path without extension (its last component made
            file-name safe by the caller, ``utils.path_names.safe_name``).
        every: record every ``every``-th tick (2: 10 frames/s).
    """

    def __init__(self, stem: str, every: int = 2) -> None:
        self.stem, self.every = stem, every
        self.writer: Optional[VideoSink] = None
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
        """Note the infractions the criteria reported since the last tick
        (route completion is not an event worth a note)."""
        events = [e for e in criteria.events()
                  if e.type not in (ROUTE_COMPLETION, ROUTE_COMPLETED)]
        for event in events[self.seen:]:
            self.notes.append((time, event_note(event.type)))
        self.seen = len(events)

    def frame(self, world, rig, agent, control, criteria,
              time: float) -> None:
        """Note this tick's new events; write a frame every ``every``-th
        tick (the camera the rig gave the agent, or a fresh render)."""
        self._new_events(criteria, time)
        if world.tick % self.every:
            return
        rgb = getattr(rig, 'last_rgb', None)
        if rgb is None:
            rgb = world.observe(render=True).rgb
        layers = None
        if self.pred is not None:
            pred, sample = self.pred
            layers = prediction_layers(self.agent.model, pred, sample)
        img = drive_frame(rgb, time, world.ego.speed, control, layers,
                          self.notes)
        if self.writer is None:
            self.writer = VideoSink(self.stem + '.mp4',
                                    1.0 / (world.dt * self.every))
        self.writer.write(img)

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
            outlined_text(img, str(len(legend)), (int(u) + 7, int(v) - 4),
                          0.5, (255, 80, 80))
        rec = result.record
        lines = [f"{rec['route_id']}: {rec['status']}",
                 'DS {:.2f} RC {:.2f} IP {:.3f}'.format(
                     rec['scores']['score_composed'],
                     rec['scores']['score_route'],
                     rec['scores']['score_penalty'])]
        lines += [f'{i + 1}: {name}' for i, name in enumerate(legend)]
        for i, line in enumerate(lines):
            outlined_text(img, line, (8, 20 + 20 * i), 0.5)
        path = self.stem + '_topdown.png'
        with atomic_output(path) as tmp:
            cv2.imwrite(tmp, img[..., ::-1])
        return path
