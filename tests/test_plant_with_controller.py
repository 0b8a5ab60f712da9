"""The simulated plant driven by the barrel's controller or the calibrated experiment set-up (combines rsb_sim,
rsb_barrel and rsbtools.experiments): the thesis's external errors and the literal PID's backlash limit cycle."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rsb_msgs.msg import BarrelCommand
from rsb_sim.dynamics import PlantParams


def test_calibrated_odometry_reproduces_the_thesis_external_errors():
    """With sim.yaml's calibrated robot, 100 repeats of (1 m, 1 m) in 5 s under the revised scheme give the
    thesis's external error (chapter 6.2.2): mean 10.2 cm, Gamma shape 5.3, x/y correlated (rho 0.88) along an
    axis within 20 deg of the thesis's 54 deg -- on another seed than the calibration's. (It lies at 39-48 deg over
    seeds, near the chord's 45 deg: the creep along the path dominates; docs/results.md.)"""
    import warnings

    from rsb_experiments.repeat_experiment import error_stats, run_repeats
    from rsbtools.experiments import configured_controller, configured_plant
    plant, errors = configured_plant(seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        r = run_repeats(100, errors, plant, controller=configured_controller(), scheme="revised")
        s = error_stats(r["true"], r["onboard"])
    assert s["external"]["mean_m"] == pytest.approx(0.102, rel=0.15)
    assert s["external"]["gamma_shape"] == pytest.approx(5.3, rel=0.3)
    assert s["rho"] == pytest.approx(0.88, abs=0.1)
    assert abs(s["major_axis_deg"] - 54.0) < 20.0


@pytest.mark.parametrize("form, chatters", [("per_second", True), ("per_cycle", False)])
def test_backlash_limit_cycle_of_the_literal_pid(form, chatters):
    """With 0.04 rad of backlash, the literal PID bangs the H-bridge between -15 and 15 at rest after the move;
    the per-cycle PID comes to rest."""
    from rsb_barrel.command_check import command_record
    from rsb_barrel.local_controller import ControllerConfig, LocalController
    from rsb_experiments.harness import Harness
    ctl = LocalController(ControllerConfig(barrel_id=1, pid_form=form))
    h = Harness([(0.0, 0.0, 0.0)], [ctl], PlantParams(backlash_left=0.04, backlash_right=0.04))
    h.run(0.1)
    assert ctl.on_command(h.t, command_record(1, 1, BarrelCommand.MODE_MOVE, (0, 0, 0), (1.0, 1.0, 0.0), 5.0)).accepted
    h.run(6.5)
    cmds = []
    h.run(1.0, each_period=lambda hh: cmds.append(hh.plant.command[0].copy()))
    peak = np.abs(np.array(cmds)).max()
    assert (peak == 15) if chatters else (peak <= 1), cmds[-5:]



def test_sim_yaml_matches_the_plant_defaults():
    """The plant block of sim.yaml is the code's defaults but for the calibrated parameters; the odometry block
    has exactly the code's fields (its values are the calibrated robot, the code's defaults the ideal one)."""
    import yaml

    from rsb_sim.dynamics import param_defaults
    cfg = yaml.safe_load((Path(__file__).resolve().parents[1] / "src/rsb_sim/config/sim.yaml").read_text())
    params = cfg["sim_node"]["ros__parameters"]
    defaults = param_defaults()
    from rsb_experiments.repeat_experiment import CALIBRATED
    calibrated = {f"plant.{name}" for where, name, *_ in CALIBRATED if where == "plant"}
    assert {f"plant.{k}": v for k, v in params["plant"].items() if f"plant.{k}" not in calibrated} == {
        k: v for k, v in defaults.items() if k.startswith("plant.") and k not in calibrated}
    assert calibrated <= {f"plant.{k}" for k in params["plant"]}
    assert {f"odometry.{k}" for k in params["odometry"]} == {k for k in defaults if k.startswith("odometry.")}
