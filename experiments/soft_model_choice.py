"""Which soft-object model: PyBullet contact stiffness or a lumped compliant shell? (DESIGN.md, Objects)

A 20 g block is pressed onto the fixed 50 mm cylinder with constant forces of 2, 5, 10 and 20 N, 1.5 s
each at 1 kHz, and the steady indentation is compared with the force-deflection law F = k * d the model
is meant to give, for several stiffnesses k (for the shell: F = k d up to its 15 mm travel):

* ``contact_stiffness``: the cylinder's ``changeDynamics(contactStiffness=k, contactDamping=...)``;
* ``lumped_shell``: ``envs.objects.CylinderObject`` (rigid core, shell on two prismatic joints with a
  spring-damper k), the model the envs use.

The summary lists measured indentation against F/k and flags tunnelling (the block passing through).

    python -m experiments.soft_model_choice [--quick] [--out DIR]
"""

from __future__ import annotations

import math
from typing import Any, Dict, List

import numpy as np
import pybullet as pb

from envs.bullet_sim import BulletSim
from envs.objects import CYLINDER_DIAMETER, CylinderObject, Material

from ._common import out_dir, parse_args, write_summary

NAME = "soft_model_choice"
FORCES = (2.0, 5.0, 10.0, 20.0)
BLOCK_MASS = 0.02
BLOCK_HALF = (0.01, 0.01, 0.005)
R = CYLINDER_DIAMETER / 2.0


def _press(sim: BulletSim, block: int, hold_steps: int, before_step=None) -> List[Dict[str, float]]:
    c = sim.client
    z0 = R + BLOCK_HALF[2]
    out = []
    for force in FORCES:
        for _ in range(hold_steps):
            if before_step is not None:
                before_step()
            c.applyExternalForce(block, -1, [0.0, 0.0, -force], [0.0, 0.0, 0.0], pb.LINK_FRAME)
            sim.step()
        z = c.getBasePositionAndOrientation(block)[0][2]
        indentation = z0 - z
        out.append({"force_N": force, "indentation_mm": indentation * 1e3,
                    "tunnelled": bool(not math.isfinite(z) or z < 0.0)})
    return out


def _block(sim: BulletSim) -> int:
    c = sim.client
    b = c.createMultiBody(BLOCK_MASS, c.createCollisionShape(pb.GEOM_BOX, halfExtents=list(BLOCK_HALF)),
                          basePosition=[0.0, 0.0, R + BLOCK_HALF[2]])
    c.changeDynamics(b, -1, linearDamping=0.0, angularDamping=0.0)
    return b


def contact_stiffness_run(k: float, hold_steps: int) -> List[Dict[str, float]]:
    sim = BulletSim(gravity=(0.0, 0.0, 0.0))
    c = sim.client
    along_y = c.getQuaternionFromEuler((math.pi / 2.0, 0.0, 0.0))
    cyl = c.createMultiBody(0.0, c.createCollisionShape(pb.GEOM_CYLINDER, radius=R, height=0.04),
                            basePosition=[0.0, 0.0, 0.0], baseOrientation=along_y)
    c.changeDynamics(cyl, -1, contactStiffness=k, contactDamping=2.0 * math.sqrt(k * BLOCK_MASS))
    out = _press(sim, _block(sim), hold_steps)
    sim.close()
    return out


def lumped_shell_run(k: float, hold_steps: int) -> List[Dict[str, float]]:
    sim = BulletSim(gravity=(0.0, 0.0, 0.0))
    obj = CylinderObject(sim, (0.0, 0.0), Material("probe", k, damping=2.0 * math.sqrt(k * 0.03)), (0.0, 0.0, 0.0))
    obj.reset()

    def spring() -> None:
        obj.sense()
        obj.actuate()

    out = _press(sim, _block(sim), hold_steps, before_step=spring)
    sim.close()
    return out


def main() -> Dict[str, Any]:
    args = parse_args(NAME, "measure the force-deflection law of the two soft-object candidates")
    directory = out_dir(args.out, NAME)
    stiffnesses = (500.0, 2000.0) if args.quick else (500.0, 1000.0, 2000.0, 5000.0)
    hold = 600 if args.quick else 1500
    rows = []
    for model, fn in (("contact_stiffness", contact_stiffness_run), ("lumped_shell", lumped_shell_run)):
        for k in stiffnesses:
            for r in fn(k, hold):
                # the shell's law includes its bottoming on the core at the material travel
                cap = Material("probe", k).travel * 1e3 if model == "lumped_shell" else math.inf
                expected = min(r["force_N"] / k * 1e3, cap)
                rows.append({"model": model, "stiffness_N_per_m": k, **r, "expected_mm": expected,
                             "ratio_measured_to_law": r["indentation_mm"] / expected if not r["tunnelled"] else None})

    def worst(model: str) -> float:
        ratios = [abs(math.log(r["ratio_measured_to_law"])) if r["ratio_measured_to_law"] and r["ratio_measured_to_law"] > 0
                  else math.inf for r in rows if r["model"] == model]
        return math.exp(max(ratios))

    summary = {"experiment": NAME, "quick": args.quick, "rows": rows,
               "worst_factor_off_law": {m: worst(m) for m in ("contact_stiffness", "lumped_shell")},
               "tunnelled": {m: any(r["tunnelled"] for r in rows if r["model"] == m)
                             for m in ("contact_stiffness", "lumped_shell")}}
    summary["chosen"] = min(("contact_stiffness", "lumped_shell"), key=lambda m: summary["worst_factor_off_law"][m])
    write_summary(directory, summary)
    lines = ["# Soft-object model choice", "", "Steady indentation of a 20 g block pressed on the 50 mm cylinder, "
             "against the law F = k d.", "", "| model | k [N/m] | F [N] | indentation [mm] | F/k [mm] | ratio |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        ratio = "tunnelled" if r["tunnelled"] else f"{r['ratio_measured_to_law']:.2f}"
        lines.append(f"| {r['model']} | {r['stiffness_N_per_m']:.0f} | {r['force_N']:.0f} | "
                     f"{r['indentation_mm']:.3f} | {r['expected_mm']:.3f} | {ratio} |")
    lines += ["", f"Worst factor off the law: {summary['worst_factor_off_law']}.",
              f"Chosen: **{summary['chosen']}**.", ""]
    (directory / "report.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
