"""hardware/README.md cannot drift from the models and the code: its generated tables (joints per
hand from the SDFs, faults, reasons, hand-check's checks, HardwareConfig) equal what
pinch_drake/hardware/wire_doc.py makes now; every config field is described; the .lcm files say
what the programs do about seq."""

import dataclasses as dc
from pathlib import Path

from pinch_drake.hardware import wire_doc
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.protocol import HAND_FAULTS, REASONS, Reason

ROOT = Path(__file__).resolve().parents[1]


def test_the_readmes_generated_tables_are_the_models_and_the_codes():
    found = wire_doc.readme_tables(wire_doc.README.read_text())
    made = wire_doc.tables()
    assert sorted(found) == sorted(made)
    for name in made:
        assert found[name] == made[name], f"table '{name}': python -m " \
                                          f"pinch_drake.hardware.wire_doc --write"


def test_every_config_field_and_reason_is_described():
    assert set(wire_doc.CONFIG_FIELDS) == {f.name for f in dc.fields(HardwareConfig)}
    assert set(REASONS) == set(Reason)
    assert set(HAND_FAULTS) == {""} | {Reason(r).label for r in (5, 6, 7, 3)}


def test_a_changed_model_would_change_the_joint_table():
    """The check can fail: the table carries the model's ranges and limits."""
    from pinch_drake.hand import SIM_HAND

    table = wire_doc.joint_table(SIM_HAND)
    assert "| 3 | `finger1/j4` | (0, 1, 0) | (-100, 0, 17) | -1.5 .. 2.5 | 2 | 0.33 |" in table


def test_the_lcm_files_say_seq_counts_messages_from_zero():
    status = (ROOT / "hardware/lcmtypes/hand_status_t.lcm").read_text()
    command = (ROOT / "hardware/lcmtypes/hand_command_t.lcm").read_text()
    assert "+1 per status message, from 0" in status
    assert "0 for the controller's first command, +1 per command" in command
    assert "round(t / period)" not in status + command
