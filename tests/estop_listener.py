"""A process that starts after an e-stop: subscribes to HAND_ESTOP and reports, as JSON on stdout,
how long after subscribing it first heard a stop, and the stop's utime (tests/test_hardware_e2e.py).

    python tests/estop_listener.py --lcm-url URL [--timeout S]
"""

import argparse
import json
import sys
import time

from pydrake.lcm import DrakeLcm

from pinch_drake.hardware.lcmtypes import estop_t


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--channel", default="HAND_ESTOP")
    parser.add_argument("--timeout", type=float, default=2.0)
    args = parser.parse_args(argv)
    lcm = DrakeLcm(args.lcm_url)
    heard = []
    lcm.Subscribe(args.channel, lambda data: heard.append((time.monotonic(), data)))
    start = time.monotonic()
    while not heard and time.monotonic() - start < args.timeout:
        lcm.HandleSubscriptions(1)
    if not heard:
        print(json.dumps({"heard": False}))
        return 1
    t, data = heard[0]
    msg = estop_t.decode(data)
    print(json.dumps({"heard": True, "after_s": t - start, "stop": msg.stop, "utime": msg.utime,
                      "source": msg.source}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
