"""What a benchmark reports beside its figures: wall time, CPU time and the load average before
and after (the machine is shared; wall time alone is not comparable between runs)."""

from __future__ import annotations

import os
import time

from pinch_drake.output import write_json


class RunClock:
    """Started when made; ``finish`` adds ``wall_s``, ``cpu_s`` and ``load_average_before_after``
    to the figures, prints them in one line and writes the JSON when asked."""

    def __init__(self) -> None:
        self.wall, self.cpu, self.load = time.perf_counter(), time.process_time(), os.getloadavg()

    def finish(self, figures: dict, json_path: str | None) -> int:
        load_after = os.getloadavg()[0]
        figures["wall_s"] = time.perf_counter() - self.wall
        figures["cpu_s"] = time.process_time() - self.cpu
        figures["load_average_before_after"] = [self.load[0], load_after]
        print(f"wall {figures['wall_s']:.0f} s, CPU {figures['cpu_s']:.0f} s, load "
              f"{self.load[0]:.1f} -> {load_after:.1f}")
        if json_path:
            write_json(json_path, figures)
        return 0
