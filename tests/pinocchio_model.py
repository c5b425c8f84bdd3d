"""An independent Pinocchio model of the same robot, built from the same numbers (issue 5): module 1
on a free-flyer, module 2 on a spherical joint, each leg a tree (θ2, θ6, θ9, θ12 and θ19) with its
loop cut at θ21 and closed by a point constraint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from octopod.rotations import angular_from_rotation_jet


class PinRobot:
    def __init__(self, robot, gravity=9.81):
        self.robot = robot
        g = robot.g
        m = pin.Model()
        m.gravity = pin.Motion(np.array([0, 0, -gravity]), np.zeros(3))
        I3 = np.eye(3)
        inertia = lambda body, i: pin.Inertia(float(body.mass[i]), body.cg[i].copy(),  # noqa
                                              body.tensor[i].copy())
        jm1 = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "module1")
        m.appendBodyToJoint(jm1, inertia(robot.modules, 0), pin.SE3.Identity())
        jm2 = m.addJoint(jm1, pin.JointModelSpherical(), pin.SE3(I3, robot.s1.copy()), "module2")
        m.appendBodyToJoint(jm2, inertia(robot.modules, 1), pin.SE3(I3, -robot.s2))
        self.legs = []
        for i in range(8):
            parent, base = (jm1, np.zeros(3)) if i < 4 else (jm2, -robot.s2)
            L = robot.links
            j2 = m.addJoint(parent, pin.JointModelRZ(), pin.SE3(I3, base + robot.hip[i]), f"q2_{i}")
            m.appendBodyToJoint(j2, inertia(L["body3"], i), pin.SE3.Identity())
            j6 = m.addJoint(j2, pin.JointModelRY(),
                            pin.SE3(I3, np.array([g("d4")[i], g("d5")[i], g("d3")[i]])), f"q6_{i}")
            m.appendBodyToJoint(j6, inertia(L["body4"], i), pin.SE3.Identity())
            j9 = m.addJoint(j6, pin.JointModelRY(),
                            pin.SE3(I3, np.array([g("d7")[i], g("d8")[i], 0.0])), f"q9_{i}")
            m.appendBodyToJoint(j9, inertia(L["body6"], i), pin.SE3.Identity())
            j12 = m.addJoint(j9, pin.JointModelRY(),
                             pin.SE3(I3, np.array([g("d10")[i], -g("d11")[i], 0.0])), f"q12_{i}")
            m.appendBodyToJoint(j12, inertia(L["body7"], i), pin.SE3.Identity())
            j19 = m.addJoint(j2, pin.JointModelRY(), pin.SE3(
                I3, np.array([g("d4")[i], g("d5")[i], g("d3")[i] - g("d18")[i]])), f"q19_{i}")
            m.appendBodyToJoint(j19, inertia(L["body5"], i), pin.SE3.Identity())
            frames = {}
            for name, joint, point in (
                    ("foot", j12, [g("d13")[i] + g("d14")[i], 0, 0]),
                    ("loop7", j12, [g("d13")[i], g("d22")[i], 0]),
                    ("loop5", j19, [g("d20")[i], 0, 0])):
                frames[name] = m.addFrame(pin.Frame(f"{name}_{i}", joint, 0,
                                                    pin.SE3(I3, np.array(point, float)),
                                                    pin.FrameType.OP_FRAME))
            self.legs.append({"joints": {"q2": j2, "q6": j6, "q9": j9, "q12": j12, "q19": j19},
                              "frames": frames})
        self.model, self.data = m, m.createData()

    def state(self, k, pc, Rc, qj):
        """q, v, a of sample k from module jets (pc, Rc: (N, 2, ...)) and angle jets."""
        m = self.model
        q, v, a = np.zeros(m.nq), np.zeros(m.nv), np.zeros(m.nv)
        w, al = angular_from_rotation_jet(Rc)
        R1, R2 = Rc.v[k, 0], Rc.v[k, 1]
        w1, w2, a1, a2 = w[k, 0], w[k, 1], al[k, 0], al[k, 1]
        q[:3] = pc.v[k, 0]
        q[3:7] = pin.Quaternion(R1).coeffs()
        q[7:11] = pin.Quaternion(R1.T @ R2).coeffs()
        vb = R1.T @ pc.d[k, 0]
        wb = R1.T @ w1
        v[:3], v[3:6] = vb, wb
        a[:3] = R1.T @ pc.dd[k, 0] - np.cross(wb, vb)
        a[3:6] = R1.T @ a1
        ws = R2.T @ (w2 - w1)
        v[6:9] = ws
        a[6:9] = R2.T @ (a2 - a1) - np.cross(R2.T @ w2, ws)
        for i, leg in enumerate(self.legs):
            for name, jid in leg["joints"].items():
                jm = m.joints[jid]
                q[jm.idx_q] = qj[name].v[k, i]
                v[jm.idx_v] = qj[name].d[k, i]
                a[jm.idx_v] = qj[name].dd[k, i]
        return q, v, a

    def residual(self, q, v, a, tau, grf, contact):
        """Relative norm of τ_RNEA − Sᵀτ − Σ J_footᵀ f outside the span of the loop Jacobians'
        transposes. tau: {"q2": (8,), "q6": …, "q19": …}; grf (8, 3) world axes."""
        m, d = self.model, self.data
        rnea = pin.rnea(m, d, q, v, a).copy()
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        J = lambda f: pin.getFrameJacobian(m, d, f, lwa)[:3]  # noqa: E731
        r = rnea.copy()
        loops = []
        for i, leg in enumerate(self.legs):
            for name in ("q2", "q6", "q19"):
                r[m.joints[leg["joints"][name]].idx_v] -= tau[name][i]
            if contact[i]:
                r -= J(leg["frames"]["foot"]).T @ grf[i]
            loops.append(J(leg["frames"]["loop7"]) - J(leg["frames"]["loop5"]))
        G = np.vstack(loops).T                      # nv × 24
        lam, *_ = np.linalg.lstsq(G, r, rcond=None)
        return np.linalg.norm(r - G @ lam) / np.linalg.norm(rnea), d

    def loop_gap(self, q, leg):
        pin.framesForwardKinematics(self.model, self.data, q)
        f = self.legs[leg]["frames"]
        return np.linalg.norm(self.data.oMf[f["loop7"]].translation
                              - self.data.oMf[f["loop5"]].translation)
