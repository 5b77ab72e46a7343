"""Record the offline simulator's results, for test_simulation_paths (run once, on the old code).

Usage: python record_simulation_before.py REPO_ROOT OUT.json
"""

import json
import sys

import numpy as np

from shaped_control.config import resolve_run
from shaped_control.core.simulation import simulate, simulate_batch

STRIDE = 97


def pick(result):
    rows = slice(None, None, STRIDE)
    return {
        "n": len(result.t_s),
        "state": result.state[rows].tolist(),
        "measured": result.measured[rows].tolist(),
        "effort_n": result.effort_n[rows].tolist(),
        "saturated": int(result.saturated.sum()),
        "abs_sum_state": float(np.abs(result.state).sum()),
        "abs_sum_measured": float(np.abs(result.measured).sum()),
        "abs_sum_effort": float(np.abs(result.effort_n).sum()),
    }


def main(root, out_path):
    def scen(name, **plant):
        return resolve_run(
            [f"{root}/config/{name}.yaml"], values={"plant": plant} if plant else None
        ).scenario

    out = {
        name: pick(simulate(scen(name)))
        for name in ("pid_unshaped", "pid_zv", "smc_unshaped", "smc_zvd")
    }
    noisy = {
        "noise_pos_m": 1e-4,
        "noise_vel_m_s": 2e-3,
        "resolution_m": 1e-5,
        "resolution_m_s": 1e-4,
        "seed": 7,
    }
    out["pid_zv_noisy"] = pick(simulate(scen("pid_zv", **noisy)))
    batch = simulate_batch(
        [
            scen("smc_zvd", **noisy),
            scen("smc_zvd", m1_kg=2.0),
            scen("smc_zvd", noise_pos_m=3e-4, seed=3, m1_kg=8.0),
            scen("smc_zvd", resolution_m=2e-4, k1_n_m=1.0),
        ]
    )
    out["smc_zvd_batch"] = [pick(r) for r in batch]
    out["_about"] = (
        f"The offline simulator's results before the performance work (main at commit c827f44), "
        f"every {STRIDE}th row and whole-run sums."
    )
    with open(out_path, "w") as stream:
        json.dump(out, stream)


if __name__ == "__main__":
    main(*sys.argv[1:3])
