"""Tactile pipeline speed: per-frame latency of processing + inference on one CPU thread (the
paper's poses arrive every ~100 ms; the target is <= 2 ms median), and the renderer's frame rate.

    python benchmarks/bench_tactile.py [--sensor 1] [--frames 500] [--json FILE]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from pinch_drake.output import write_json  # noqa: E402
from pinch_drake.tactile.evaluate import frame_latency_ms  # noqa: E402
from pinch_drake.tactile.model import load_model  # noqa: E402
from pinch_drake.tactile.process import process_frame  # noqa: E402
from pinch_drake.tactile.render import RenderConfig, TacTipRenderer  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", type=int, default=1, choices=(1, 2))
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    model = load_model(args.sensor)
    renderer = TacTipRenderer(args.sensor, RenderConfig(**model.info["data"]["render"]))
    rng = np.random.default_rng(0)
    poses = model.ranges.sample(rng, args.frames)
    renderer.render(*poses[0], rng)
    start = time.perf_counter()
    frames = [renderer.render(*pose, rng) for pose in poses]
    render_fps = len(frames) / (time.perf_counter() - start)
    latency = frame_latency_ms(model, frames)
    start = time.perf_counter()
    for frame in frames:
        process_frame(frame)
    processing_ms = 1e3 * (time.perf_counter() - start) / len(frames)
    width, height = renderer.config.size
    figures = {"latency_ms": latency, "render_fps": render_fps, "sensor": args.sensor,
               "frames": args.frames, "render_size": [width, height], "threads": 1,
               "processing_mean_ms": processing_ms, "cpu_count": os.cpu_count(),
               "load_average_1min": os.getloadavg()[0], "torch": torch.__version__}
    print(f"tactile sensor {args.sensor}: processing + inference {latency['median']:.3f} ms "
          f"median, {latency['p99']:.3f} ms p99 per frame (one thread, {args.frames} frames); "
          f"renderer {render_fps:.0f} frames/s at {width} x {height}; processing alone "
          f"{processing_ms:.3f} ms mean (load average {figures['load_average_1min']:.1f} on "
          f"{os.cpu_count()} cores)")
    if args.json:
        write_json(args.json, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
