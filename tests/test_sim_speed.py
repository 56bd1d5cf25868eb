"""The continuous-time plant option (``plant.time_step: 0`` with ``scenario.simulator``) and the
progress lines of long simulations (docs/sim_speed.md)."""

import io

import pytest

from pinch_drake import simulation
from pinch_drake.cli import main
from pinch_drake.scenario import ScenarioError, load_scenario

CONTINUOUS = ("plant.time_step=0", "simulator.integration_scheme=implicit_euler",
              "simulator.accuracy=1e-3", "simulator.max_step_size=1e-3")


def test_progress_lines_report_sim_time_wall_time_and_eta(monkeypatch):
    now = [0.0]
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    lines = simulation.ProgressLines(30.0, period=5.0, clock=lambda: now[0])
    for _ in range(10):
        now[0] += 2.0  # 2 wall s per sim s: 0.5 x real time
        lines.update(1.0)
    out = err.getvalue().splitlines()
    assert out == ["  t = 3.0/30.0 sim s, wall 6 s, ETA 54 s (0.50 x real time)",
                   "  t = 6.0/30.0 sim s, wall 12 s, ETA 48 s (0.50 x real time)",
                   "  t = 9.0/30.0 sim s, wall 18 s, ETA 42 s (0.50 x real time)"]
    assert all(line.startswith(simulation.PROGRESS_PREFIX) for line in out)


def test_progress_lines_are_silent_when_not_shown(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    now = [0.0]
    lines = simulation.ProgressLines(1.0, show=False, period=0.0, clock=lambda: now[0])
    now[0] = 10.0
    lines.update(0.5)
    assert err.getvalue() == ""


@pytest.mark.parametrize("quiet", [False, True])
def test_simulate_prints_progress_lines_off_a_terminal_unless_quiet(capsys, monkeypatch, quiet):
    monkeypatch.setattr(simulation, "PROGRESS_PERIOD_S", 0.0)  # a line after every chunk
    code = main(["simulate", "sim_cube", "--duration", "0.1", *(["--quiet"] if quiet else [])])
    captured = capsys.readouterr()
    assert code in (0, 1), captured.err
    progress = [line for line in captured.err.splitlines()
                if line.startswith(simulation.PROGRESS_PREFIX)]
    if quiet:
        assert progress == []
    else:
        assert len(progress) >= 2 and progress[-1].startswith("  t = 0.1/0.1 sim s, wall ")


def test_a_continuous_plant_needs_an_implicit_integrator():
    with pytest.raises(ScenarioError, match=r"simulator\.integration_scheme: 'runge_kutta3' "
                                            r"\(choose from implicit_euler"):
        load_scenario("sim_cube", ["plant.time_step=0"])
    with pytest.raises(ScenarioError, match=r"simulator\.accuracy: must be in \(0, 1\]"):
        load_scenario("sim_cube", [*CONTINUOUS, "simulator.accuracy=0"])
    with pytest.raises(ScenarioError, match=r"simulator\.max_step_size: must be > 0 s"):
        load_scenario("sim_cube", [*CONTINUOUS, "simulator.max_step_size=-1"])
    with pytest.raises(ScenarioError, match=r"plant\.time_step: must be > 0 s \(a discrete "
                                            r"plant\) or 0"):
        load_scenario("sim_cube", ["plant.time_step=-0.001"])


def test_the_simulator_runs_the_scenarios_integrator():
    from pydrake.systems.analysis import ExtractSimulatorConfig

    from pinch_drake.diagram import build_closed_loop
    from pinch_drake.rig import resolve

    scenario = load_scenario("sim_trapezoid", CONTINUOUS)
    loop = build_closed_loop(resolve(scenario))
    assert loop.station.plant.time_step() == 0
    simulator = simulation.make_simulator(loop)
    config = ExtractSimulatorConfig(simulator)
    assert config.integration_scheme == "implicit_euler"
    assert (config.accuracy, config.max_step_size) == pytest.approx((1e-3, 1e-3))
    simulation.advance(simulator, 0.02, progress=False)
    assert simulator.get_context().get_time() == pytest.approx(0.02)


DEFAULT_OBJECTS = ("sim_cube", "sim_trapezoid", "sim_sphere")


@pytest.mark.slow
@pytest.mark.parametrize("name", DEFAULT_OBJECTS)
def test_the_continuous_plant_ends_at_the_reference_equilibrium(simulated, name):
    """Issue #12: from the same start, the continuous sim station and the rigid reference station
    end within 1 mm (tip centres) and 1 deg (object orientation) of each other after 30 s."""
    from pinch_drake.analysis.metrics import equilibrium_shift

    shift = equilibrium_shift(simulated(name, 30.0, "reference"),
                              simulated(name, 30.0, "sim", *CONTINUOUS))
    assert max(shift["tip_positions_mm"]) <= 1.0, shift
    assert shift["object_rotation_deg"] <= 1.0, shift


@pytest.mark.slow
@pytest.mark.parametrize("name", DEFAULT_OBJECTS)
def test_the_continuous_plant_converges_with_its_loaded_contacts_at_rest(simulated, name):
    """Issue #12: issue #2's criteria at the scenario's thresholds, every contact slipping at
    most 1e-5 m/s and the joints at most 1e-4 rad/s at the end of the 30 s run."""
    from pinch_drake.analysis.metrics import compute_metrics

    m = compute_metrics(simulated(name, 30.0, "sim", *CONTINUOUS))
    assert m["converged"], m["failed_criteria"]
    assert max(m["slip_speed_m_s"]) <= 1e-5, m["slip_speed_m_s"]
    assert m["final_joint_speed_max"] <= 1e-4, m["final_joint_speed_max"]


def _python_systems_feeding_the_plant(station) -> list[str]:
    """Names of the Python systems whose outputs reach the plant's inputs through systems
    without state of their own (a hold stops the walk: what is behind it runs at its period)."""
    diagram, plant = station.diagram, station.plant
    sources = {(dst.get_name(), int(i)): src
               for (dst, i), (src, _) in diagram.connection_map().items()}
    todo = [(plant.get_name(), i) for i in range(plant.num_input_ports())]
    found, seen = [], set()
    while todo:
        source = sources.get(todo.pop())
        if source is None or source is plant or source.get_name() in seen:
            continue
        seen.add(source.get_name())
        if not type(source).__module__.startswith("pydrake"):
            found.append(source.get_name())
        if source.num_discrete_state_groups() == 0 and source.num_abstract_states() == 0:
            todo += [(source.get_name(), i) for i in range(source.num_input_ports())]
    return found


@pytest.mark.parametrize("name", DEFAULT_OBJECTS)
def test_no_python_system_runs_at_the_plants_rate(name):
    """Between a hold and the plant, only Drake's C++ systems (the sim station's force sum was a
    Python system evaluated on every plant step)."""
    from pinch_drake.diagram import make_station
    from pinch_drake.rig import resolve

    station = make_station(resolve(load_scenario(name)), "sim")
    assert _python_systems_feeding_the_plant(station) == []
    assert not station.diagram.HasInputPort("disturbance.applied_spatial_force")


def test_a_scenario_with_pulses_gets_the_disturbance_input_beside_the_spin_friction():
    from pinch_drake.diagram import make_station
    from pinch_drake.rig import resolve

    scenario = load_scenario("sim_cube", ["perturbation={pulses: [{start: 0.1}]}"])
    station = make_station(resolve(scenario), "sim")
    assert station.diagram.HasInputPort("disturbance.applied_spatial_force")
    mux = station.diagram.GetSubsystemByName("applied_forces")
    assert type(mux).__name__.startswith("ExternallyAppliedSpatialForceMultiplexer")
    assert _python_systems_feeding_the_plant(station) == []
