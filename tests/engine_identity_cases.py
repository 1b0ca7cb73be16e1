"""Cases and the digest of the engine-trajectory identity test (``test_engine_identity``).

A digest is the sha256 of the run's t, q, qdot arrays (float64, C order, in that order) and
of its status and t_fail: two runs with the same digest are bit for bit the same trajectory
with the same outcome. ``python -m tests.engine_identity_cases`` prints every case's digest
as JSON (how ``tests/golden/engine_trajectories_sha256.json`` was written).
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys

import numpy as np

from models.column import ColumnParams, ColumnState
from models.settings import RunSettings

#: default column at half its flutter load (F_fl = 199.4 N at gamma = 0.0981) and beyond it
HALF = 99.70
BEYOND = 1.5 * 199.40

#: (case name, engine name, engine keywords, params keywords, q0, settings keywords).
#: Short runs (seconds of CPU in all): the canonical load over 2 s at the default step;
#: a t_end that is not a multiple of the step (the last partial step); a run that leaves
#: max_angle (diverged, stopped at its step); dampers; a chain of 3 links; the other
#: integrators.
CASES = [
    ("mujoco-canonical", "mujoco", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("mujoco-partial", "mujoco", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 1.0004}),
    ("mujoco-diverged", "mujoco", {}, {"F": BEYOND}, (0.1, 0.1), {"t_end": 10.0, "max_angle": 0.6}),
    ("mujoco-damped", "mujoco", {}, {"F": HALF, "c1": 0.3, "c2": 0.2}, (0.1, 0.1), {"t_end": 1.0}),
    ("mujoco-chain3", "mujoco", {}, {"F": 30.0, "N": 3}, (0.1, 0.1, 0.1), {"t_end": 1.0}),
    ("mujoco-euler", "mujoco", {"integrator": "Euler"}, {"F": HALF}, (0.1, 0.1), {"t_end": 0.5, "dt": 1e-4}),
    ("mujoco-implicit", "mujoco", {"integrator": "implicit"}, {"F": HALF, "c1": 0.3}, (0.1, 0.1), {"t_end": 0.5, "dt": 1e-4}),
    ("mujoco-dead", "mujoco", {"tip_load": "dead"}, {"F": 20.0}, (0.1, 0.1), {"t_end": 1.0}),
    ("mujoco-xfrc", "mujoco", {"follower_path": "xfrc"}, {"F": HALF}, (0.1, 0.1), {"t_end": 1.0}),
    ("exudyn-canonical", "exudyn", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("exudyn-partial", "exudyn", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 1.00004}),
    ("exudyn-diverged", "exudyn", {}, {"F": BEYOND}, (0.1, 0.1), {"t_end": 10.0, "max_angle": 0.6, "dt": 1e-3}),
    ("exudyn-damped", "exudyn", {}, {"F": HALF, "c1": 0.3, "c2": 0.2}, (0.1, 0.1), {"t_end": 1.0}),
    ("exudyn-chain3", "exudyn", {}, {"F": 30.0, "N": 3}, (0.1, 0.1, 0.1), {"t_end": 1.0}),
    ("exudyn-dead", "exudyn", {"tip_load": "dead"}, {"F": 20.0}, (0.1, 0.1), {"t_end": 1.0}),
    ("exudyn-tree-canonical", "exudyn-tree", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0, "dt": 0.01}),
    ("exudyn-tree-steps", "exudyn-tree", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("exudyn-tree-diverged", "exudyn-tree", {}, {"F": BEYOND}, (0.1, 0.1), {"t_end": 10.0, "max_angle": 0.6, "dt": 0.01}),
    ("exudyn-tree-chain3", "exudyn-tree", {}, {"F": 30.0, "N": 3}, (0.1, 0.1, 0.1), {"t_end": 1.0, "dt": 0.01}),
    ("pybullet-canonical", "pybullet", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("pybullet-partial", "pybullet", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 1.00004}),
    ("pybullet-diverged", "pybullet", {}, {"F": BEYOND}, (0.1, 0.1), {"t_end": 10.0, "max_angle": 0.6, "dt": 1e-3}),
    ("pybullet-chain3", "pybullet", {}, {"F": 30.0, "N": 3}, (0.1, 0.1, 0.1), {"t_end": 1.0}),
    ("pybullet-dead", "pybullet", {"tip_load": "dead"}, {"F": 20.0}, (0.1, 0.1), {"t_end": 1.0}),
    ("pinocchio-canonical", "pinocchio", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0, "dt": 0.01}),
    ("pinocchio-steps", "pinocchio", {}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("pinocchio-diverged", "pinocchio", {}, {"F": BEYOND}, (0.1, 0.1), {"t_end": 10.0, "max_angle": 0.6, "dt": 0.01}),
    ("pinocchio-rk4", "pinocchio", {"integrator": "RK4"}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0}),
    ("pinocchio-rk45", "pinocchio", {"integrator": "RK45"}, {"F": HALF}, (0.1, 0.1), {"t_end": 2.0, "dt": 0.01}),
    ("pinocchio-damped", "pinocchio", {}, {"F": HALF, "c1": 0.3, "c2": 0.2}, (0.1, 0.1), {"t_end": 1.0, "dt": 0.01}),
    ("pinocchio-chain3", "pinocchio", {}, {"F": 30.0, "N": 3}, (0.1, 0.1, 0.1), {"t_end": 1.0, "dt": 0.01}),
    ("pinocchio-dead", "pinocchio", {"tip_load": "dead"}, {"F": 20.0}, (0.1, 0.1), {"t_end": 1.0, "dt": 0.01}),
]


def run_case(case):
    """The Trajectory of one case."""
    from models.engines import get_engine
    _, engine, kw, pkw, q0, skw = case
    return get_engine(engine)(**kw).simulate(ColumnParams(**pkw), ColumnState(q=q0),
                                             RunSettings(**skw))


def digest(traj) -> str:
    """sha256 over t, q, qdot (float64 bytes) and the outcome (status, t_fail)."""
    h = hashlib.sha256()
    for a in (traj.t, traj.q, traj.qdot):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    h.update(f"{traj.status}|{traj.t_fail!r}|{len(traj.t)}".encode())
    return h.hexdigest()


def platform_tag() -> str:
    """Where the digests were recorded: bits depend on the CPU, libm and engine builds."""
    from importlib.metadata import version
    libs = ",".join(f"{d}={version(d)}" for d in ("numpy", "scipy", "mujoco", "exudyn", "pybullet", "pin"))
    return f"{platform.machine()}|{platform.system()}|py{sys.version_info[0]}.{sys.version_info[1]}|{libs}"


def main() -> None:
    out = {"platform": platform_tag(), "digests": {}}
    for case in CASES:
        traj = run_case(case)
        out["digests"][case[0]] = {"sha256": digest(traj), "status": traj.status,
                                   "t_fail": traj.t_fail, "samples": len(traj.t)}
        print(case[0], traj.status, len(traj.t), traj.t_fail, file=sys.stderr)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
