"""Bad input to the hardware commands (`hardware`, `fake-hand`, `hand-check`, `estop`,
`tactile-node`): exit 2 and one line on stderr naming the option or field and what would be
valid, before any work, no traceback; LCM's own complaints (which it prints and then carries on
with a bus that never delivers) are caught, not passed through. In-process calls of the CLI's
main, stderr captured at the file descriptor (LCM writes there from C)."""

import time

import pytest

from pinch_drake import cli
from pinch_drake.hardware import commands

EXIT_USER_ERROR, EXIT_FAILED = 2, 1


def run(capfd, *argv):
    start = time.monotonic()
    code = cli.main(list(argv))
    out, err = capfd.readouterr()
    return code, out, err, time.monotonic() - start


def assert_one_line(err, *names):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("argv, names", [
    (("fake-hand", "sim_cube", "--lcm-url", "foo://"), ("--lcm-url foo://", "provider", "udpm://")),
    (("hardware", "sim_cube", "--lcm-url", "udpm://300.1.1.1:7667"),
     ("--lcm-url", "300.1.1.1", "multicast")),
    (("hardware", "sim_cube", "--lcm-url", "udpm://239.255.76.67:7667?ttl=abc"),
     ("--lcm-url", "ttl")),
    (("hand-check", "--lcm-url", "garbage"), ("--lcm-url garbage", "invalid URL")),
    (("estop", "--lcm-url", "foo://"), ("--lcm-url foo://",)),
    (("tactile-node", "--sensor", "1", "--camera", "0", "--lcm-url", "foo://"), ("--lcm-url",)),
])
def test_a_url_lcm_cannot_use_is_one_line_naming_the_option(capfd, argv, names):
    code, out, err, seconds = run(capfd, *argv)
    assert code == EXIT_USER_ERROR and out == ""
    line = assert_one_line(err, *names)
    assert seconds < 5.0  # not the 10 s wait for a hand
    print(line)


def test_a_bad_url_in_the_hardware_config_names_the_field(capfd, tmp_path):
    config = tmp_path / "hw.yaml"
    config.write_text("lcm_url: foo://\n")
    code, _, err, _ = run(capfd, "fake-hand", "sim_cube", "--hardware-config", str(config))
    assert code == EXIT_USER_ERROR
    assert_one_line(err, str(config), "lcm_url", "provider")


@pytest.mark.parametrize("field, value", [("contact_frames_fallback", "guess"),
                                          ("stale_pose", "-1"), ("estop_repeat_period", "0")])
def test_a_bad_new_config_field_is_named(capfd, tmp_path, field, value):
    config = tmp_path / "hw.yaml"
    config.write_text(f"{field}: {value}\n")
    code, _, err, _ = run(capfd, "hardware", "sim_cube", "--lcm-url", "memq://",
                          "--hardware-config", str(config))
    assert code == EXIT_USER_ERROR
    assert_one_line(err, field)


@pytest.mark.parametrize("option, value", [("--duration", "inf"), ("--duration", "nan"),
                                           ("--real-time-rate", "inf"),
                                           ("--real-time-rate", "0")])
def test_a_duration_or_rate_that_is_not_finite_and_positive_is_rejected(capfd, option, value):
    code, _, err, seconds = run(capfd, "fake-hand", "sim_cube", "--lcm-url", "memq://", option,
                                value)
    assert code == EXIT_USER_ERROR
    assert_one_line(err, option)
    assert seconds < 5.0


@pytest.mark.parametrize("option", ["--slack", "--period", "--wait"])
def test_hand_check_rejects_a_non_positive_option(capfd, option):
    code, _, err, _ = run(capfd, "hand-check", "--lcm-url", "memq://", option, "0")
    assert code == EXIT_USER_ERROR
    assert_one_line(err, option)


def test_no_hand_is_a_failed_run_saying_none_arrived(capfd, monkeypatch):
    monkeypatch.setattr(commands, "FIRST_STATUS_TIMEOUT", 0.2)
    code, _, err, _ = run(capfd, "hardware", "sim_cube", "--lcm-url", "memq://",
                          "--duration", "0.01")
    assert code == EXIT_FAILED
    assert_one_line(err, "no valid hand status", "none arrived", "nothing was commanded")


def test_a_hardware_config_file_is_read(tmp_path):
    """Every field of the file over the defaults (an int where a float is due included)."""
    from pinch_drake.hardware.config import load_hardware_config

    config = tmp_path / "hw.yaml"
    config.write_text("stale_status: 1\ncontact_frames_fallback: antipodal\n"
                      "torque_limits: [1, 2, 3, 4]\n")
    loaded = load_hardware_config(str(config))
    assert (loaded.stale_status, loaded.contact_frames_fallback) == (1.0, "antipodal")
    assert loaded.torque_limits == [1, 2, 3, 4] and loaded.stale_command == 0.05


@pytest.mark.parametrize("text, names", [
    ("stale_status: 0.1\nstale_status: 0.2\n", ["stale_status", "twice"]),
    ("hold_kp: fast\n", ["hold_kp"]),
    ("torque_limits: 3\n", ["torque_limits"]),
    ("- 1\n- 2\n", ["mapping"]),
])
def test_a_hardware_config_is_read_strictly(capfd, tmp_path, text, names):
    """The same strict reader as the scenarios: a key given twice, a value of the wrong type, a
    file that is not a mapping, each one line naming the file and what is wrong."""
    config = tmp_path / "hw.yaml"
    config.write_text(text)
    code, _, err, _ = run(capfd, "hardware", "sim_cube", "--lcm-url", "memq://",
                          "--hardware-config", str(config))
    assert code == EXIT_USER_ERROR
    assert_one_line(err, str(config), *names)


def test_hand_check_with_no_hand_says_so_in_one_line(capfd):
    code, out, err, seconds = run(capfd, "hand-check", "--lcm-url", "memq://", "--wait", "0.2")
    assert code == EXIT_FAILED
    assert_one_line(err, "no status", "HAND_STATUS", "memq://")
    assert "0 of 16 checks passed" in out  # the table and the verdict stay on stdout
    assert seconds < 10.0
