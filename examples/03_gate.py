"""03 — The gate: jogs that would lose force control are refused, with the reason.

Tilting the capsule's heading from "down" toward horizontal +y drives the UR5 toward a wrist
configuration where the force metric w collapses; the gate refuses the jog that would cross the
threshold and accepts the jog back. Each jog is judged on the rule's basis: its prediction
(the controller's own step, iterated at its pace) against the current target's prediction.

    python examples/03_gate.py
"""

import math

import numpy as np

from sim.arm.model import ArmMagnet
from sim.controller.capsule_controller import CapsuleController
from sim.gate import GateBasis, GateLimits, JogFrame, JogKind, Predictor, judge_jog, predict_path
from sim.params import load_params
from sim.scenario.presets import hover_configuration

params = load_params()
arm = ArmMagnet(params)
predictor = Predictor(CapsuleController(arm, params))
centre = np.asarray(params.scene.tank_center_m)
heading = np.array([0.0, 0.0, -1.0])
hold = predict_path(predictor.controller, hover_configuration(arm, params), centre, centre, heading)
basis = GateBasis(hold.q_rad, centre, hold.w)
limits = GateLimits(w_threshold=8.0)
tilt = np.array([math.radians(10.0), 0.0, 0.0])  # rotate 10° about world +x

for k in range(12):
    d = judge_jog(predictor, limits, basis, centre, heading, JogKind.HEADING, JogFrame.WORLD, tilt)
    w_pred = "—" if d.w_gate is None else f"{d.w_gate:.2f}"
    verdict = "accepted" if d.accepted else "REFUSED"
    print(f"jog {k + 1}: {verdict}  w held {d.w_hold:.2f} → predicted {w_pred}")
    if not d.accepted:
        print("   reason:", d.reason)
        break
    basis = GateBasis(d.q_predicted_rad, centre, d.w_predicted)
    heading = d.target_heading

back = judge_jog(predictor, limits, basis, centre, heading, JogKind.HEADING, JogFrame.WORLD, -tilt)
verdict = "accepted" if back.accepted else "refused"
print(f"jog back: {verdict} (w held {back.w_hold:.2f} → predicted {back.w_predicted:.2f})")
