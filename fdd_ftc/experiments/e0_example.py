"""E0: the example scenario in closed loop (computed torque on the true state), and Table 4.

Not a result of the paper: it exercises the whole pipeline (scenario -> loop -> tables -> recording)
and prints the arm's parameters (the paper's lost Table 4, SPEC D2).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..control import ComputedTorque
from ..loop import simulate
from ..paper_scenarios import example
from ..recording import Recording
from ..reports import Table, summarise
from .common import diverged_at
from ..sim_views import log_simulation, simulation_blueprint
from .registry import ExperimentResult, RunContext, experiment

PROFILES = {"quick": dict(horizon=5.0, seeds=2), "paper": dict(horizon=20.0, seeds=10)}


def table4(arm) -> Table:
    frame = pd.DataFrame(arm.table(), columns=["symbol", "value", "unit", "meaning"])
    return Table("table4_arm_parameters", "Table 4: parameters of the 2-DoF arm (SPEC D2)", frame)


@experiment("e0", title="example scenario, computed-torque tracking with faults", reproduces="Table 4 (parameters)")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["seeds"])
    scenario = example().with_(horizon=prof["horizon"], seeds=tuple(seeds))
    controller = ComputedTorque(scenario.arm)
    result = simulate(scenario, controller, progress=ctx.progress)

    e = result.error  # (B, N+1, 2)
    gone = diverged_at(result.t, result.x)
    after = result.t >= 2.0
    rows = []
    for j in range(2):
        metrics = {
            "RMSE e [rad]": np.sqrt(np.mean(e[:, :, j] ** 2, axis=1)),
            "RMSE e after 2 s [rad]": np.sqrt(np.mean(e[:, after, j] ** 2, axis=1)),
            "max |u| [N m]": np.abs(result.u_applied[:, :, j]).max(axis=1),
        }
        for name, values in metrics.items():
            rows.append({"joint": j + 1, "metric": name, **summarise(values, gone)})
    tracking = Table(
        "e0_example_tracking",
        "E0: computed-torque tracking of the example scenario (faults not compensated)",
        pd.DataFrame(rows),
        notes=f"Scenario `example` (reproduce/scenarios/example.toml), horizon {scenario.horizon} s, Te = {scenario.Te} s. "
        "seed0 = first seed; mean and std over the runs that did not diverge.",
    )
    path = ctx.rrd_path("e0")
    with Recording(path, "e0", seed=seeds[0], properties=ctx.recording_properties) as rec:
        log_simulation(rec, result, "computed_torque", run=0)
        rec.blueprint(simulation_blueprint("computed_torque"))
    return ExperimentResult(tables=[table4(scenario.arm), tracking], recordings=[path], seeds=seeds)
