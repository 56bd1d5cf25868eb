"""Tactile pipeline speed: per-frame latency of processing + inference on one CPU thread (the
paper's poses arrive every ~100 ms; the target is <= 2 ms median), and the renderers' frame
rates (target >= 300 frames/s on one core, goal 1000): the gel model on flat presses (the
training data), on edges (a contact solve per frame) and the kinematic model beside it,
interleaved in blocks in one process, in wall and CPU time, with the load average around it.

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
from pinch_drake.tactile.geometry import ContactGeometry  # noqa: E402
from pinch_drake.tactile.render import KINEMATIC, RenderConfig, TacTipRenderer  # noqa: E402


def render_rates(sensor: int, poses: np.ndarray, blocks: int = 5) -> dict:
    """Frames/s (wall and CPU) of each renderer over ``poses``, in ``blocks`` interleaved
    blocks: gel flat presses, gel edges (along x, a cube's 90 deg), kinematic flat presses."""
    import cv2

    cv2.setNumThreads(1)
    renderers = {"gel_flat": TacTipRenderer(sensor), "kinematic_flat":
                 TacTipRenderer(sensor, RenderConfig(**KINEMATIC))}
    renderers["gel_edge"] = renderers["gel_flat"]
    edges = [ContactGeometry.edge(z, ContactGeometry.from_pose(z, r, p).normal, [1.0, 0.2, 0.0])
             for z, r, p in poses]
    jobs = {"gel_flat": lambda rng, k: renderers["gel_flat"].render(*poses[k], rng),
            "gel_edge": lambda rng, k: renderers["gel_edge"].render_contact(edges[k], rng),
            "kinematic_flat": lambda rng, k: renderers["kinematic_flat"].render(*poses[k], rng)}
    for name, job in jobs.items():  # warm up: tables, JIT
        job(np.random.default_rng(0), 0)
    wall = {k: 0.0 for k in jobs}
    cpu = {k: 0.0 for k in jobs}
    frames = {k: 0 for k in jobs}
    edge_frames = max(1, len(poses) // 10)  # an edge costs a contact solve: fewer of them
    chunk = len(poses) // blocks
    for b in range(blocks):
        for name, job in jobs.items():
            count = max(1, edge_frames // blocks) if name == "gel_edge" else chunk
            rng = np.random.default_rng([b, len(name)])
            t0, c0 = time.perf_counter(), time.process_time()
            for k in range(b * chunk, b * chunk + count):
                job(rng, k % len(poses))
            wall[name] += time.perf_counter() - t0
            cpu[name] += time.process_time() - c0
            frames[name] += count
    return {name: {"frames": frames[name], "wall_fps": frames[name] / wall[name],
                   "cpu_fps": frames[name] / cpu[name]} for name in jobs}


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
    load_before = os.getloadavg()
    rates = render_rates(args.sensor, poses)
    load_after = os.getloadavg()
    frames = [renderer.render(*pose, rng) for pose in poses]
    render_fps = rates["kinematic_flat"]["wall_fps"]
    latency = frame_latency_ms(model, frames)
    start = time.perf_counter()
    for frame in frames:
        process_frame(frame)
    processing_ms = 1e3 * (time.perf_counter() - start) / len(frames)
    width, height = renderer.config.size
    figures = {"latency_ms": latency, "render_fps": render_fps, "sensor": args.sensor,
               "frames": args.frames, "render_size": [width, height], "threads": 1,
               "processing_mean_ms": processing_ms, "cpu_count": os.cpu_count(),
               "load_average_1min": os.getloadavg()[0], "torch": torch.__version__,
               "renderers": rates, "render_load_before": list(load_before),
               "render_load_after": list(load_after)}
    print(f"tactile sensor {args.sensor}: processing + inference {latency['median']:.3f} ms "
          f"median, {latency['p99']:.3f} ms p99 per frame (one thread, {args.frames} frames); "
          f"network's own (kinematic) renderer {render_fps:.0f} frames/s at {width} x {height}; "
          f"processing alone "
          f"{processing_ms:.3f} ms mean (load average {figures['load_average_1min']:.1f} on "
          f"{os.cpu_count()} cores)")
    for name, r in rates.items():
        print(f"renderer {name}: {r['wall_fps']:.0f} frames/s wall, {r['cpu_fps']:.0f} frames/s "
              f"CPU ({r['frames']} frames, one thread)")
    print(f"load average before {load_before[0]:.2f}, after {load_after[0]:.2f} "
          f"(1 min, {os.cpu_count()} cores)")
    if args.json:
        write_json(args.json, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
