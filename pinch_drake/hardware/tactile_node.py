"""`pinch-drake tactile-node`: camera frames -> the paper's processing -> tactile_image_t messages.

The same processing function as the simulated sensor's (pinch_drake.tactile.process), so a real
TacTip plugs into the controller side unchanged. With a calibration file, the node's first
STARTUP_FRAMES raw frames (started with the hand open, nothing touching: a few hundred ms before
closing) calibrate the contact detector (tactile.contact.ContactDetector: its no-contact
reference and threshold from this sensor's own frames today, issue 13 item 3), saved for the
pose estimator to load (ContactDetector.load) and test each raw frame with.
"""

from __future__ import annotations

import time
from pathlib import Path

from pinch_drake.output import UserError


def open_camera(camera: str):
    """A cv2.VideoCapture of a device number ("0") or a video file; UserError if it cannot open."""
    import cv2

    if camera.isdigit():
        capture = cv2.VideoCapture(int(camera))
    elif Path(camera).is_file():
        capture = cv2.VideoCapture(camera)
    else:
        raise UserError(f"--camera {camera}: neither a device number nor a video file")
    if not capture.isOpened():
        raise UserError(f"--camera {camera}: OpenCV cannot open it")
    return capture


def publish_frames(capture, sensor_id: int, publish, max_frames: int | None = None,
                   pace: bool = False, calibrated=None, calibration_frames: int = 0) -> int:
    """Reads frames until the source ends (or ``max_frames``), publishes each processed frame
    with ``publish(message)``; ``pace`` plays a file at its own frame rate. With ``calibrated``,
    the first ``calibration_frames`` raw frames calibrate a ContactDetector, passed to
    ``calibrated(detector)`` once they are in. Returns the count."""
    from pinch_drake.tactile.contact import ContactDetector

    import cv2

    from pinch_drake.hardware.protocol import wall_utime
    from pinch_drake.hardware.translators import image_message
    from pinch_drake.tactile.process import process_frame

    fps = capture.get(cv2.CAP_PROP_FPS) if pace else 0.0
    startup = []
    count, start = 0, time.monotonic()
    while max_frames is None or count < max_frames:
        ok, frame = capture.read()
        if not ok:
            break
        utime = wall_utime()
        try:
            image = process_frame(frame)
        except ValueError as e:
            raise UserError(f"camera frame {count}: {e}") from None
        if calibrated is not None and count < calibration_frames:
            startup.append(frame)
            if len(startup) == calibration_frames:
                calibrated(ContactDetector.calibrate(startup))
        publish(image_message(sensor_id, image, utime))
        count += 1
        if fps > 0:
            time.sleep(max(0.0, start + count / fps - time.monotonic()))
    return count


def run_tactile_node(args) -> int:
    from pinch_drake.hardware.bus import open_lcm
    from pinch_drake.hardware.config import load_hardware_config

    config = load_hardware_config(args.hardware_config)
    lcm = open_lcm(args.lcm_url or config.lcm_url,
                   "--lcm-url" if args.lcm_url else "lcm_url (hardware config)")
    channel = f"{config.tactile_image_channel}{args.sensor}"
    capture = open_camera(args.camera)
    from pinch_drake.tactile.contact import STARTUP_FRAMES

    path = getattr(args, "calibration", None)

    def calibrated(detector):
        detector.save(path)
        print(f"tactile-node: sensor {args.sensor}: contact threshold {detector.threshold:.3f} "
              f"grey levels from {STARTUP_FRAMES} start-up frames (no-contact "
              f"{detector.startup['mean']:.3f} +- {detector.startup['std']:.3f}); wrote {path}")

    start = time.monotonic()
    count = publish_frames(capture, args.sensor, lambda msg: lcm.Publish(channel, msg.encode()),
                           args.frames, pace=not args.camera.isdigit(),
                           calibrated=calibrated if path else None,
                           calibration_frames=STARTUP_FRAMES)
    elapsed = time.monotonic() - start
    print(f"tactile-node: sensor {args.sensor}: {count} frames on {channel} "
          f"({count / elapsed if elapsed > 0 else 0:.1f} frames/s)")
    return 0
