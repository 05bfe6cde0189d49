"""The video writer of the driving videos: MP4 (OpenCV ``mp4v``) or GIF.

Frames are uint8 [H, W, 3] BGR (OpenCV's order). Every frame is padded
(black, bottom and right) or cropped to one frame size, so frames with
fewer panels (a tick without a model output) keep the video's size, and
then scaled.
"""
from typing import Any, List, Optional, Tuple

import numpy as np


class VideoSink:
    """Writes frames of one size to ``path`` (``.gif``: GIF, else MP4).

    Args:
        path: output file; a ``.gif`` name writes a GIF when released.
        fps: frames per second.
        size: frame (height, width) in pixels before scaling; None takes
            the first frame's size (the file is then opened at that
            frame).
        scale: resize factor of the written frames.

    Raises:
        OSError: OpenCV cannot write an ``mp4v`` video at ``path``.
    """

    def __init__(self, path: str, fps: float,
                 size: Optional[Tuple[int, int]] = None,
                 scale: float = 1.0) -> None:
        self.path, self.fps, self.scale = path, fps, scale
        self.gif = path.lower().endswith('.gif')
        self.frames: List[Any] = []
        self.count = 0
        self.video = None
        self.height = self.width = 0
        self.out_size = (0, 0)
        if size is not None:
            self._open(size)

    def _open(self, size: Tuple[int, int]) -> None:
        import cv2
        self.height, self.width = size
        self.out_size = (max(1, int(round(self.width * self.scale))),
                         max(1, int(round(self.height * self.scale))))
        if self.gif:
            return
        self.video = cv2.VideoWriter(
            self.path, cv2.VideoWriter_fourcc(*'mp4v'), self.fps,
            self.out_size)
        if not self.video.isOpened():
            raise OSError(f'{self.path}: OpenCV cannot write an mp4v video '
                          'here')

    def write(self, img: np.ndarray) -> None:
        """Add one uint8 [H, W, 3] BGR frame."""
        import cv2
        h, w = img.shape[:2]
        if not self.height:
            self._open((h, w))
        canvas = np.zeros((self.height, self.width, 3), np.uint8)
        canvas[:min(h, self.height), :min(w, self.width)] = \
            img[:self.height, :self.width]
        if self.scale != 1.0:
            canvas = cv2.resize(canvas, self.out_size,
                                interpolation=cv2.INTER_AREA)
        self.count += 1
        if self.gif:
            from PIL import Image
            self.frames.append(Image.fromarray(canvas[..., ::-1]).convert(
                'P', palette=Image.ADAPTIVE))
        else:
            self.video.write(canvas)

    def release(self) -> None:
        """Finish the file (a GIF is written now)."""
        if self.video is not None:
            self.video.release()
        elif self.frames:
            self.frames[0].save(self.path, save_all=True,
                                append_images=self.frames[1:],
                                duration=int(round(1000 / self.fps)),
                                loop=0)


__all__ = ['VideoSink']
