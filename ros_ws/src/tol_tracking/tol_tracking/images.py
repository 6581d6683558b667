"""sensor_msgs/Image data as numpy arrays, without cv_bridge (which PyPI does not have).

Pure numpy + OpenCV: the node passes the message's fields, so this is tested without ROS.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

#: Encodings taken (sensor_msgs/image_encodings.hpp names) -> channels.
ENCODINGS = {"mono8": 1, "rgb8": 3, "bgr8": 3}


class EncodingError(ValueError):
    """An image this module does not convert (its encoding, or a size that does not fit)."""


def grey_image(encoding: str, height: int, width: int, step: int, data: Any) -> np.ndarray:
    """The image as a grey uint8 array (height x width): mono8 as it is, rgb8 and bgr8
    converted (OpenCV's luma weights). Rows may be padded (``step`` >= width * channels).
    ``data``: bytes, array.array('B') (rclpy's uint8[]) or any buffer of bytes. Raises
    EncodingError for another encoding (16-bit, Bayer, YUV, ...) or inconsistent sizes."""
    if encoding not in ENCODINGS:
        raise EncodingError(f"image encoding {encoding!r} is not supported (use "
                            f"{', '.join(ENCODINGS)})")
    channels = ENCODINGS[encoding]
    if height <= 0 or width <= 0:
        raise EncodingError(f"image of {width}x{height} pixels")
    if step < width * channels:
        raise EncodingError(f"image step {step} < width {width} x {channels} bytes")
    buffer = np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)
    if buffer.size < step * (height - 1) + width * channels:
        raise EncodingError(f"image data of {buffer.size} bytes, {width}x{height} {encoding} "
                            f"with step {step} needs {step * height}")
    if buffer.size < step * height:       # the last row's padding may be left out
        buffer = np.concatenate([buffer, np.zeros(step * height - buffer.size, np.uint8)])
    rows = buffer[:step * height].reshape(height, step)[:, :width * channels]
    if channels == 1:
        return np.ascontiguousarray(rows)
    pixels = rows.reshape(height, width, 3)
    code = cv2.COLOR_RGB2GRAY if encoding == "rgb8" else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(np.ascontiguousarray(pixels), code)


def image_fields(frame: np.ndarray, encoding: str) -> dict[str, Any]:
    """The sensor_msgs/Image fields (height, width, encoding, step, data) of a grey (H x W)
    or BGR (H x W x 3) uint8 frame, in ``encoding`` -- what a camera driver publishes."""
    if encoding not in ENCODINGS:
        raise EncodingError(f"image encoding {encoding!r} is not supported")
    if frame.ndim == 2 and ENCODINGS[encoding] == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    elif frame.ndim == 3 and ENCODINGS[encoding] == 1:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if encoding == "rgb8":
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    frame = np.ascontiguousarray(frame, dtype=np.uint8)
    return {"height": frame.shape[0], "width": frame.shape[1], "encoding": encoding,
            "is_bigendian": 0, "step": frame.shape[1] * ENCODINGS[encoding],
            "data": frame.tobytes()}
