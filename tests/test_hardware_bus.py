"""pinch_drake/hardware/bus.py: the Inbox reads every message of a channel, in order, which a
DrakeLcm subscription over udpm does not (it holds one between two HandleSubscriptions and
discards the rest: the measurement below is why the Inbox exists); open_lcm's errors."""

import json
import subprocess
import sys

import pytest
from pydrake.lcm import DrakeLcm

from pinch_drake.hardware.bus import Inbox, ManualClock, MonotonicClock, open_lcm
from pinch_drake.hardware.netns import PREAMBLE, can_make_namespaces
from pinch_drake.output import UserError

URL = "udpm://239.255.76.67:7667?ttl=0"
BURST = """
import json, time
from pydrake.lcm import DrakeLcm
from pinch_drake.hardware.bus import Inbox
drake = DrakeLcm("{url}")
got = []
drake.Subscribe("BURST", got.append)
inbox = Inbox(drake, "BURST")
publisher = DrakeLcm("{url}")
for k in range(50):
    publisher.Publish("BURST", bytes([k]))
time.sleep(0.1)
for _ in range(5):
    drake.HandleSubscriptions(0)
lost, messages = inbox.since(0)
print(json.dumps({{"drake": [m[0] for m in got], "inbox": [m[0] for m in messages],
                  "lost": lost}}))
"""


@pytest.mark.skipif(not can_make_namespaces(), reason="needs root to create a network namespace")
def test_over_udpm_an_inbox_gets_every_message_a_drake_subscription_one():
    out = subprocess.run(["unshare", "-n", "bash", "-c", PREAMBLE + f"{sys.executable} -c '"
                          + BURST.format(url=URL).replace("'", '"') + "'"],
                         capture_output=True, text=True, timeout=60, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    print("50 messages published between two polls:", {k: len(v) if isinstance(v, list) else v
                                                       for k, v in result.items()})
    assert result["drake"] == [0]  # DrakeLcm: the first kept, 49 discarded
    assert result["inbox"] == list(range(50)) and result["lost"] == 0


def test_inbox_numbers_messages_and_forgets_what_was_read():
    lcm = DrakeLcm("memq://")
    inbox = Inbox(lcm, "X")
    for k in range(5):
        lcm.Publish("X", bytes([k]))
    lcm.HandleSubscriptions(0)
    assert inbox.since(0) == (0, [bytes([k]) for k in range(5)])
    assert inbox.since(3) == (0, [bytes([3]), bytes([4])])
    assert inbox.since(0) == (3, [bytes([3]), bytes([4])])  # 0..2 gone since since(3)
    assert inbox.end == 5


def test_a_full_inbox_drops_the_oldest_and_says_how_many_its_reader_lost():
    lcm = DrakeLcm("memq://")
    inbox = Inbox(lcm, "X", capacity=3)
    for k in range(5):
        lcm.Publish("X", bytes([k]))
    lcm.HandleSubscriptions(0)
    lost, messages = inbox.since(0)
    assert lost == 2 and messages == [bytes([2]), bytes([3]), bytes([4])]


def test_clocks():
    clock = ManualClock(1.5)
    assert clock.now() == 1.5
    slow = MonotonicClock(0.5)
    a = slow.now()
    b = MonotonicClock(1.0).now()
    assert b == pytest.approx(2 * a, rel=1e-3)


@pytest.mark.parametrize("url, says", [("foo://", "provider"), ("garbage", "invalid URL"),
                                        ("udpm://239.255.76.67:99999", "port")])
def test_open_lcm_turns_lcms_complaint_into_one_user_error(url, says):
    with pytest.raises(UserError) as error:
        open_lcm(url, "--lcm-url")
    message = str(error.value)
    assert message.startswith(f"--lcm-url {url}: ") and says in message and "\n" not in message
