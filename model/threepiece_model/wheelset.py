"""A single conical wheelset on lateral and yaw springs: the small model that checks the stability code.

Linear theory of Wickens (1965) as in Iwnicki (ed.), Handbook of Railway Vehicle Dynamics (2006), ch. 9: a wheelset
with conicity gamma, rolling radius r0 and contact semi-spacing b0, restrained by a lateral spring k_y and a yaw
spring k_psi to a body moving straight at speed V; Kalker's linear creep forces with coefficients f11 (longitudinal)
and f22 (lateral) per wheel; no spin creep, no gravitational stiffness or gyroscopic terms (the textbook problem whose
critical speed is known in closed form).

Axes as the wagon (x forward, y left, z up, yaw about z). q = [y, psi]. Per wheel (left at y = +b0):

    longitudinal creepage  xi_L = -(b0 psi_dot / V + gamma y / r0),  xi_R = -xi_L
    lateral creepage       xi_y = y_dot / V - psi

so that

    m y''   = -2 f22 (y_dot / V - psi) - k_y y
    I psi'' = -2 f11 b0 (b0 psi_dot / V + gamma y / r0) - k_psi psi

With f11, f22 -> infinity the critical speed is V_c^2 = (r0 b0 / gamma) (k_psi + k_y b0^2) / (I + m b0^2), and the
kinematic oscillation (Klingel) has wavelength 2 pi sqrt(r0 b0 / gamma).

The same exporter and code generator as the wagon turn this into `threepiece_generated::wheelset`.
"""

import casadi as ca

PARAMS = [
    ("wheelset.mass", "kg", "positive", "wheelset mass"),
    ("wheelset.yaw_inertia", "kg m^2", "positive", "wheelset yaw inertia"),
    ("wheelset.wheel_radius", "m", "positive", "nominal rolling radius r0"),
    ("wheelset.contact_semi_spacing", "m", "positive", "half distance of the contact points b0"),
    ("wheelset.conicity", "-", "positive", "effective conicity gamma"),
    ("suspension.lateral_stiffness", "N/m", "nonnegative", "lateral spring k_y to the moving body"),
    ("suspension.yaw_stiffness", "N m/rad", "nonnegative", "yaw spring k_psi to the moving body"),
    ("creep.f11", "N", "positive", "Kalker longitudinal creep coefficient per wheel"),
    ("creep.f22", "N", "positive", "Kalker lateral creep coefficient per wheel"),
]


class Wheelset:
    def __init__(self):
        self.p = ca.SX.sym("p", len(PARAMS))
        (m, inertia, r0, b0, gamma, ky, kpsi, f11, f22) = [self.p[i] for i in range(len(PARAMS))]
        self.q = ca.SX.sym("q", 2)
        self.qd = ca.SX.sym("qd", 2)
        self.speed = ca.SX.sym("speed")
        y, psi = self.q[0], self.q[1]
        yd, psid = self.qd[0], self.qd[1]
        v = self.speed
        fy = -2 * f22 * (yd / v - psi) - ky * y
        mz = -2 * f11 * b0 * (b0 * psid / v + gamma * y / r0) - kpsi * psi
        self.force = ca.vertcat(fy, mz)
        self.mass = ca.diag(ca.vertcat(m, inertia))

    def param_names(self):
        return [p[0] for p in PARAMS]

    def functions(self):
        q, qd, v, p = self.q, self.qd, self.speed, self.p
        # directional derivatives in parameter space (forward mode): for a direction dp, the change of the mass
        # matrix and of the force Jacobians; with dp = e_k, their derivatives in parameter k (the state matrix's
        # dA/dp of the eigenvalue sensitivity, src/stability/wheelset.rs)
        dp = ca.SX.sym("dp", len(PARAMS))
        jq, jqd = ca.jacobian(self.force, q), ca.jacobian(self.force, qd)

        def along(m):
            return ca.reshape(ca.jtimes(ca.vec(m), p, dp), m.size1(), m.size2())

        return [
            ca.Function("mass_matrix", [p], [self.mass], ["p"], ["mass"]),
            ca.Function("forces", [q, qd, v, p], [self.force], ["q", "qd", "speed", "p"], ["f"]),
            ca.Function(
                "forces_jac",
                [q, qd, v, p],
                [ca.jacobian(self.force, q), ca.jacobian(self.force, qd)],
                ["q", "qd", "speed", "p"],
                ["df_dq", "df_dqd"],
            ),
            ca.Function("mass_matrix_dp", [p, dp], [along(self.mass)], ["p", "dp"], ["dmass"]),
            ca.Function(
                "forces_jac_dp",
                [q, qd, v, p, dp],
                [along(jq), along(jqd)],
                ["q", "qd", "speed", "p", "dp"],
                ["ddf_dq", "ddf_dqd"],
            ),
        ]

    def metadata(self):
        return {
            "model": "wheelset",
            "description": "single conical wheelset on lateral and yaw springs, linear creep (model/threepiece_model/wheelset.py)",
            "bodies": ["wheelset"],
            "state_names": ["wheelset.y", "wheelset.yaw"],
            "params": [{"name": n, "unit": u, "constraint": c, "description": d} for (n, u, c, d) in PARAMS],
        }
