"""The C66 wagon of Xia, Cole & Wolfs: 11 rigid bodies, 66 degrees of freedom, written symbolically in CasADi SX.

Axis convention (used everywhere in threepiece)
------------------------------------------------
Every body is described in its own moving track frame, which travels along the track centreline at the wagon's
speed V, at the body's own nominal station s (distance along the track from the car body centre):

- x forward (direction of travel), y to the left, z up; right-handed;
- the origin is on the track centreline at rail-top level; the frame is rolled by the track's cant angle;
- roll phi about x, pitch theta about y, yaw psi about z; body rotation R = Rz(psi) Ry(theta) Rx(phi).

Track inputs, per body, at the body's own station (4 values each, `track[4*body + k]`):

- k = 0: curvature kappa (1/m), positive for a curve turning to the left (centre at +y);
- k = 1: cant angle phi_c (rad), the roll of the track plane about +x (positive raises the left rail, so a left-hand
  curve with superelevation of its outer, right, rail has phi_c < 0);
- k = 2: cant rate dphi_c/ds (rad/m);
- k = 3: torsion kappa_t of the track centreline (1/m).

A point given in the frame of body j is carried into the frame of body i (distance a = s_j - s_i ahead) with the
first-order transformation of the paper's eq. 10, using the track values at the reference body i:

    p_i = t(a) + A(a) p_j,  t = [a, kappa a^2 cos(phi_c)/2, -kappa a^2 sin(phi_c)/2],
    A = I + skew(a w),       w = [dphi_c/ds - kappa_t, kappa sin(phi_c), kappa cos(phi_c)]

so that on a curve the connection elements see the paper's "extra relative displacements" (eqs. 11-12) at q = 0.

Generalised coordinates q are the body's displacement (x, y, z) from its nominal centre of gravity position and its
rotation (roll, pitch, yaw), in its own track frame. Kinetic energy uses the small-rotation form 1/2 qd' M qd with a
constant diagonal M; positions of connection points use the exact rotation matrices, and all spring forces are
derived as -grad(potential), so the smooth model is exactly conservative when damping is zero. Wheelsets spin at
V/r0 about their axle; their rotation matrix leaves the pitch (spin) angle out, since the wheelset is axisymmetric
and the spin perturbation can drift without bound (it enters the contact kinematics only as a material rotation).

What is not here: the friction elements (adapters, wedges, the centre bowls' friction moment, the side bearers' top
face), clearance stops and wheel/rail contact forces. For those the model
emits element kinematics (relative displacement e, velocity e_dot = G qd, and G = de/dq); the runtime adds each
element's generalised force -G' f from its constitutive law (f the element force, positive in the sense of e, i.e.
f = k e for a spring).

Moving-frame inertia that is kept: centrifugal force V^2 kappa and gravity resolved in the canted frame, on every
body; wheelset gyroscopic moments with the frame's rotation rate included (the steady curving roll moment). Coriolis
and Euler terms of the frame's rotation on body translation (of order 2 V kappa qd) are left out, as in the paper's
model; they are small for the curvatures of railway track.
"""

import casadi as ca

from . import params as P

G_ACC = 9.81  # m/s^2, gravitational acceleration (standard value rounded as in most railway codes)

DOFS = ["x", "y", "z", "roll", "pitch", "yaw"]
N_BODIES = 11
N_DOF = 6 * N_BODIES

# (name, kind, station factor (a_b, a_f), lateral sign of the nominal CG (in units of b_w))
BODIES = [
    ("carbody", "carbody", (0, 0), 0),
    ("bolster_1", "bolster", (1, 0), 0),
    ("bolster_2", "bolster", (-1, 0), 0),
    ("sideframe_1L", "sideframe", (1, 0), 1),
    ("sideframe_1R", "sideframe", (1, 0), -1),
    ("sideframe_2L", "sideframe", (-1, 0), 1),
    ("sideframe_2R", "sideframe", (-1, 0), -1),
    ("wheelset_1", "wheelset", (1, 1), 0),
    ("wheelset_2", "wheelset", (1, -1), 0),
    ("wheelset_3", "wheelset", (-1, 1), 0),
    ("wheelset_4", "wheelset", (-1, -1), 0),
]
BODY_INDEX = {b[0]: i for i, b in enumerate(BODIES)}

# truck t (1 = leading, 2 = trailing): bolster, left side frame, right side frame, its two wheelsets
TRUCKS = {
    1: ("bolster_1", "sideframe_1L", "sideframe_1R", ("wheelset_1", "wheelset_2")),
    2: ("bolster_2", "sideframe_2L", "sideframe_2R", ("wheelset_3", "wheelset_4")),
}
SIDES = [("L", 1), ("R", -1)]

# Element outputs, per element, in order
ADAPTER_COMPONENTS = ["dx", "dy", "dz", "normal_force"]
WEDGE_COMPONENTS = ["dx", "dy", "dz", "dx_inner", "dx_outer"]
BOWL_COMPONENTS = ["yaw", "normal_force"]
SIDE_BEARER_COMPONENTS = ["dx", "dy", "dz", "normal_force"]
WHEEL_COMPONENTS = ["cx", "cy", "cz", "y", "z", "roll", "yaw"]


def skew(w):
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def rot(phi, theta, psi):
    cx, sx = ca.cos(phi), ca.sin(phi)
    cy, sy = ca.cos(theta), ca.sin(theta)
    cz, sz = ca.cos(psi), ca.sin(psi)
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cx, -sx), ca.horzcat(0, sx, cx))
    ry = ca.vertcat(ca.horzcat(cy, 0, sy), ca.horzcat(0, 1, 0), ca.horzcat(-sy, 0, cy))
    rz = ca.vertcat(ca.horzcat(cz, -sz, 0), ca.horzcat(sz, cz, 0), ca.horzcat(0, 0, 1))
    return ca.mtimes([rz, ry, rx])


def rot_no_pitch(phi, psi):
    cx, sx = ca.cos(phi), ca.sin(phi)
    cz, sz = ca.cos(psi), ca.sin(psi)
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cx, -sx), ca.horzcat(0, sx, cx))
    rz = ca.vertcat(ca.horzcat(cz, -sz, 0), ca.horzcat(sz, cz, 0), ca.horzcat(0, 0, 1))
    return ca.mtimes(rz, rx)


class Wagon:
    """Builds the symbolic model; `functions()` returns the CasADi Functions that are exported."""

    def __init__(self):
        self.q = ca.SX.sym("q", N_DOF)
        self.qd = ca.SX.sym("qd", N_DOF)
        self.track = ca.SX.sym("track", 4 * N_BODIES)
        self.speed = ca.SX.sym("speed", 1)
        self.p = ca.SX.sym("p", len(P.NAMES))
        self.potential = 0
        self.dampers = []  # (relative displacement expression, damping coefficient)
        self._rot = {}
        self._build()

    # ---- helpers ----
    def par(self, name):
        return self.p[P.index(name)]

    def station(self, body):
        fab, faf = BODIES[BODY_INDEX[body]][2]
        return fab * self.par("geometry.truck_semi_spacing") + faf * self.par("geometry.axle_half_spacing")

    def kind(self, body):
        return BODIES[BODY_INDEX[body]][1]

    def cg_nominal(self, body):
        """Nominal CG position in the body's own track frame."""
        b = BODY_INDEX[body]
        kind = self.kind(body)
        y0 = BODIES[b][3] * self.par("geometry.adapter_semi_spacing")
        h = self.par("wheelset.wheel_radius") if kind == "wheelset" else self.par(kind + ".cg_height")
        return ca.vertcat(0, y0, h)

    def coords(self, body):
        b = BODY_INDEX[body]
        return self.q[6 * b : 6 * b + 6]

    def rotation(self, body):
        """Rotation matrix of the body in its track frame (built once per body, so that its sines and cosines are
        shared by every expression that uses them)."""
        if body not in self._rot:
            c = self.coords(body)
            if self.kind(body) == "wheelset":
                self._rot[body] = rot_no_pitch(c[3], c[5])
            else:
                self._rot[body] = rot(c[3], c[4], c[5])
        return self._rot[body]

    def track_at(self, body):
        b = BODY_INDEX[body]
        return [self.track[4 * b + k] for k in range(4)]

    def point(self, body, r):
        """Position (own track frame) of the body-fixed point whose nominal offset from the CG is r."""
        c = self.coords(body)
        return self.cg_nominal(body) + c[0:3] + ca.mtimes(self.rotation(body), r)

    def nominal_point(self, body, r):
        return self.cg_nominal(body) + r

    def frame_rate(self, ref):
        kappa, phi_c, dphi_c, kappa_t = self.track_at(ref)
        return ca.vertcat(dphi_c - kappa_t, kappa * ca.sin(phi_c), kappa * ca.cos(phi_c))

    def to_frame(self, ref, body, p):
        """Paper eq. 10: carry point p from the frame of `body` into the frame of `ref` (track values at ref)."""
        a = self.station(body) - self.station(ref)
        kappa, phi_c, _, _ = self.track_at(ref)
        t = ca.vertcat(a, 0.5 * kappa * a**2 * ca.cos(phi_c), -0.5 * kappa * a**2 * ca.sin(phi_c))
        w = a * self.frame_rate(ref)
        return t + p + ca.cross(w, p)

    def relative(self, ref, r_ref, body, r_body):
        """Displacement of the point of `body` relative to the point of `ref`, in the frame of `ref`.

        The two points coincide in the design position on straight track (their nominal positions are the same
        point), so the result is zero at q = 0 on straight track and the paper's extra displacement on curves."""
        return self.to_frame(ref, body, self.point(body, r_body)) - self.point(ref, r_ref)

    def spring(self, d, k, c=None):
        """Linear spring-damper acting on the relative displacement components d (diagonal stiffness k)."""
        for i in range(d.shape[0]):
            self.potential += 0.5 * k[i] * d[i] ** 2
            if c is not None and c[i] is not None:
                self.dampers.append((d[i], c[i]))

    # ---- the model ----
    def _build(self):
        par = self.par
        V = self.speed[0]
        g = G_ACC
        r0 = par("wheelset.wheel_radius")
        b0 = par("wheelset.contact_semi_spacing")
        b_w = par("geometry.adapter_semi_spacing")
        a_f = par("geometry.axle_half_spacing")

        # mass matrix (diagonal, constant)
        masses = []
        for name, kind, _, _ in BODIES:
            m = par(kind + ".mass")
            if kind == "wheelset":
                inert = [par("wheelset.roll_inertia"), par("wheelset.spin_inertia"), par("wheelset.yaw_inertia")]
            else:
                inert = [par(kind + ".roll_inertia"), par(kind + ".pitch_inertia"), par(kind + ".yaw_inertia")]
            masses += [m, m, m] + inert
        self.mass_diag = ca.vertcat(*masses)

        # gravity and centrifugal force in each body's canted track frame: a constant force, potential -F.u
        self.applied = ca.SX.zeros(N_DOF)
        for i, (name, kind, _, _) in enumerate(BODIES):
            m = par(kind + ".mass")
            kappa, phi_c, _, _ = self.track_at(name)
            fy = -m * (V**2 * kappa * ca.cos(phi_c) + g * ca.sin(phi_c))
            fz = m * (V**2 * kappa * ca.sin(phi_c) - g * ca.cos(phi_c))
            u = self.coords(name)
            self.potential += -(fy * u[1] + fz * u[2])

        # centre bowl and side bearers: car body (reference frame, paper eq. 11 uses the car body's track values)
        # against each bolster
        self.bowl_elems = []
        self.bowl_names = []
        self.side_bearer_elems = []
        self.side_bearer_names = []
        for t, (bol, sfl, sfr, wss) in TRUCKS.items():
            a = self.station(bol)
            zb = par("bowl.height")
            r_cb = ca.vertcat(a, 0, zb) - self.cg_nominal("carbody")
            r_bo = ca.vertcat(0, 0, zb) - self.cg_nominal(bol)
            d = self.relative("carbody", r_cb, bol, r_bo)
            self.spring(d, [par("bowl.kx"), par("bowl.ky"), par("bowl.kz")])
            # relative rotation (small angles) of bolster against car body, frame rotation included
            rel_rot = self.coords(bol)[3:6] + (a * self.frame_rate("carbody")) - self.coords("carbody")[3:6]
            self.spring(
                rel_rot,
                [par("bowl.k_roll"), par("bowl.k_pitch"), par("bowl.k_yaw")],
                [None, None, par("bowl.c_yaw")],
            )
            # the bowl's friction moment (runtime): relative yaw and the plate's vertical load (compression positive)
            self.bowl_elems.append(ca.vertcat(rel_rot[2], par("bowl.kz") * d[2]))
            self.bowl_names.append("bowl_%d" % t)
            for side, sgn in SIDES:
                ys = sgn * par("side_bearer.semi_spacing")
                zs = par("side_bearer.height")
                r_cb = ca.vertcat(a, ys, zs) - self.cg_nominal("carbody")
                r_bo = ca.vertcat(0, ys, zs) - self.cg_nominal(bol)
                d = self.relative("carbody", r_cb, bol, r_bo)
                # constant contact side bearer: preloaded spring, force preload + kz d_z (d_z > 0 compresses it);
                # potential 1/2 kz d_z^2 + preload d_z
                self.spring(d[2:3], [par("side_bearer.kz")], [par("side_bearer.cz")])
                self.potential += par("side_bearer.preload") * d[2]
                normal = par("side_bearer.preload") + par("side_bearer.kz") * d[2]
                self.side_bearer_elems.append(ca.vertcat(d, normal))
                self.side_bearer_names.append("sidebearer_%d%s" % (t, side))

        # spring nests: bolster end against side frame (same station; side frame is the reference)
        for t, (bol, sfl, sfr, wss) in TRUCKS.items():
            for sf, (side, sgn) in zip((sfl, sfr), SIDES):
                yn = sgn * par("nest.semi_spacing")
                zn = par("nest.height")
                r_bo = ca.vertcat(0, yn, zn) - self.cg_nominal(bol)
                r_sf = ca.vertcat(0, yn, zn) - self.cg_nominal(sf)
                d = self.relative(sf, r_sf, bol, r_bo)
                self.spring(
                    d,
                    [par("nest.kx"), par("nest.ky"), par("nest.kz")],
                    [par("nest.cx"), par("nest.cy"), par("nest.cz")],
                )

        # side frame / adapter: vertical stiff spring (paper Fig. 6) + element kinematics of the friction surface
        # (side frame is the reference frame; paper eq. 12 uses the bolster's track values, which are the side
        # frame's: same station)
        self.adapter_elems = []
        self.adapter_names = []
        for t, (bol, sfl, sfr, wss) in TRUCKS.items():
            for ws in wss:
                for sf, (side, sgn) in zip((sfl, sfr), SIDES):
                    ya = sgn * b_w
                    za = par("adapter.height")
                    xa = self.station(ws) - self.station(sf)
                    r_sf = ca.vertcat(xa, ya, za) - self.cg_nominal(sf)
                    r_ws = ca.vertcat(0, ya, za) - self.cg_nominal(ws)
                    d = self.relative(sf, r_sf, ws, r_ws)
                    self.spring(d[2:3], [par("adapter.kz")], [par("adapter.cz")])
                    normal = par("adapter.kz") * d[2]  # compression positive: wheelset pushed up into the frame
                    self.adapter_elems.append(ca.vertcat(d, normal))
                    self.adapter_names.append("adapter_%s%s" % (ws.split("_")[1], side))

        # friction wedges: bolster against side-frame column, two per bolster end (front face x>0, rear face x<0)
        self.wedge_elems = []
        self.wedge_names = []
        for t, (bol, sfl, sfr, wss) in TRUCKS.items():
            for sf, (side, sgn) in zip((sfl, sfr), SIDES):
                for face, xs in (("front", 1), ("rear", -1)):
                    xw = xs * par("wedge.half_spacing_x")
                    yw = sgn * par("nest.semi_spacing")
                    zw = par("wedge.height")
                    r_bo = ca.vertcat(xw, yw, zw) - self.cg_nominal(bol)
                    r_sf = ca.vertcat(xw, yw, zw) - self.cg_nominal(sf)
                    d = self.relative(sf, r_sf, bol, r_bo)
                    # the column face's inner and outer edge points (toward / away from the track centreline):
                    # their approach dx differs when the bolster yaws against the side frame (truck warp)
                    edges = []
                    for ye in (-sgn, sgn):
                        off = ca.vertcat(0, ye * 0.5 * par("wedge.face_width"), 0)
                        edges.append(self.relative(sf, r_sf + off, bol, r_bo + off)[0])
                    self.wedge_elems.append(ca.vertcat(d, edges[0], edges[1]))
                    self.wedge_names.append("wedge_%d%s_%s" % (t, side, face))

        # wheel/rail contacts: nominal contact point of each wheel (material point: includes the spin perturbation)
        self.wheel_elems = []
        self.wheel_names = []
        for name, kind, _, _ in BODIES:
            if kind != "wheelset":
                continue
            c = self.coords(name)
            for side, sgn in SIDES:
                r_c = ca.vertcat(0, sgn * b0, -r0)
                pc = self.point(name, r_c) - self.nominal_point(name, r_c)
                # the spin perturbation to first order with the nominal lever (-r0 along x): the spin angle drifts
                # without bound (the wheelset creeps), so it must not multiply the roll/yaw dependence of the lever
                pc = pc + c[4] * ca.vertcat(-r0, 0, 0)
                self.wheel_elems.append(ca.vertcat(pc, c[1], c[2], c[3], c[5]))
                self.wheel_names.append("wheel_%s%s" % (name.split("_")[1], side))

        # the drawbar: the train holds the car body at the moving frame's speed (without it the creep losses of
        # hunting and curving slow the wagon down relative to its frame, and the wheelsets' spin angles drift)
        self.spring(self.coords("carbody")[0:1], [par("towing.kx")], [par("towing.cx")])

        # generalised forces: -grad(potential), viscous dampers, wheelset gyroscopic moments
        q, qd = self.q, self.qd
        f = -ca.gradient(self.potential, q)
        for d, c in self.dampers:
            gd = ca.jacobian(d, q)
            vel = ca.mtimes(gd, qd)
            f -= ca.mtimes(gd.T, c * vel)
        for name, kind, _, _ in BODIES:
            if kind != "wheelset":
                continue
            b = BODY_INDEX[name]
            spin = par("wheelset.spin_inertia") * V / r0  # angular momentum of the spin about the axle
            w = V * self.frame_rate(name)
            gyro = ca.SX.zeros(N_DOF)
            gyro[6 * b + 3] = spin * (qd[6 * b + 5] + w[2])
            gyro[6 * b + 5] = -spin * (qd[6 * b + 3] + w[0])
            f += gyro
        self.force = f
        self.elements = ca.vertcat(
            *(self.adapter_elems + self.wedge_elems + self.wheel_elems + self.bowl_elems + self.side_bearer_elems)
        )
        self.kinetic = 0.5 * ca.dot(self.mass_diag * qd, qd)

    def element_names(self):
        names = []
        for n in self.adapter_names:
            names += ["%s.%s" % (n, c) for c in ADAPTER_COMPONENTS]
        for n in self.wedge_names:
            names += ["%s.%s" % (n, c) for c in WEDGE_COMPONENTS]
        for n in self.wheel_names:
            names += ["%s.%s" % (n, c) for c in WHEEL_COMPONENTS]
        for n in self.bowl_names:
            names += ["%s.%s" % (n, c) for c in BOWL_COMPONENTS]
        for n in self.side_bearer_names:
            names += ["%s.%s" % (n, c) for c in SIDE_BEARER_COMPONENTS]
        return names

    def functions(self):
        q, qd, tr, v, p = self.q, self.qd, self.track, self.speed, self.p
        mass = ca.diag(self.mass_diag)
        e = self.elements
        edot = ca.jtimes(e, q, qd)
        cse = ca.cse  # common subexpression elimination over each function's outputs
        # parameter derivatives: the Jacobians of the forces and element kinematics in p (the equilibrium residual's
        # dR/dp), and the directional derivatives in parameter space of the force and element Jacobians along dp
        # (dA/dp of the eigenvalue sensitivity, with dp = e_k)
        dp = ca.SX.sym("dp", p.numel())
        lam = ca.SX.sym("lam", e.numel())
        jq, jqd, g = ca.jacobian(self.force, q), ca.jacobian(self.force, qd), ca.jacobian(e, q)

        def along(m):
            return ca.reshape(ca.jtimes(ca.vec(m), p, dp), m.size1(), m.size2())

        return [
            ca.Function("mass_matrix", [p], [mass], ["p"], ["mass"]),
            ca.Function("forces", [q, qd, tr, v, p], [cse(self.force)], ["q", "qd", "track", "speed", "p"], ["f"]),
            ca.Function(
                "forces_jac",
                [q, qd, tr, v, p],
                cse([ca.jacobian(self.force, q), ca.jacobian(self.force, qd)]),
                ["q", "qd", "track", "speed", "p"],
                ["df_dq", "df_dqd"],
            ),
            ca.Function(
                "elements", [q, qd, tr, p], cse([e, edot]), ["q", "qd", "track", "p"], ["e", "e_dot"]
            ),
            ca.Function("elements_jac", [q, tr, p], [cse(ca.jacobian(e, q))], ["q", "track", "p"], ["de_dq"]),
            # the right-hand side's three in one: forces, element kinematics and G, the same expressions as in
            # `forces`, `elements` and `elements_jac`, so the same values, with their common subexpressions (the
            # bodies' sines and cosines, rotations and attachment points) evaluated once
            ca.Function(
                "forces_elements",
                [q, qd, tr, v, p],
                cse([self.force, e, edot, g]),
                ["q", "qd", "track", "speed", "p"],
                ["f", "e", "e_dot", "de_dq"],
            ),
            ca.Function(
                "forces_dp", [q, qd, tr, v, p], [cse(ca.jacobian(self.force, p))], ["q", "qd", "track", "speed", "p"],
                ["df_dp"],
            ),
            ca.Function("elements_dp", [q, tr, p], [cse(ca.jacobian(e, p))], ["q", "track", "p"], ["de_dp"]),
            ca.Function(
                "forces_jac_dp",
                [q, qd, tr, v, p, dp],
                cse([along(jq), along(jqd)]),
                ["q", "qd", "track", "speed", "p", "dp"],
                ["ddf_dq", "ddf_dqd"],
            ),
            ca.Function(
                "elements_jac_dp", [q, tr, p, dp], [cse(along(g))], ["q", "track", "p", "dp"], ["dde_dq"]
            ),
            # d(G' lam)/dq for element forces lam held fixed: the term of the equilibrium residual's exact Jacobian
            # (R = f - G' K e) that Newton leaves out, for the implicit-function derivative dq0/dp of the
            # sensitivity study
            ca.Function(
                "elements_jac_t_dq",
                [q, tr, p, lam],
                [cse(ca.jacobian(ca.mtimes(g.T, lam), q))],
                ["q", "track", "p", "lam"],
                ["dgtl_dq"],
            ),
            ca.Function(
                "energy",
                [q, qd, tr, v, p],
                [cse(ca.vertcat(self.kinetic, self.potential))],
                ["q", "qd", "track", "speed", "p"],
                ["kinetic_potential"],
            ),
        ]

    def metadata(self):
        return {
            "model": "wagon",
            "description": "C66 wagon of Xia, Cole & Wolfs: 11 bodies, 66 DOF (see model/threepiece_model/wagon.py)",
            "bodies": [b[0] for b in BODIES],
            "dofs": DOFS,
            "state_names": ["%s.%s" % (b[0], d) for b in BODIES for d in DOFS],
            "track_names": ["%s.%s" % (b[0], k) for b in BODIES for k in ("curvature", "cant", "cant_rate", "torsion")],
            "params": [{"name": n, "unit": u, "constraint": c, "description": d} for (n, u, c, d) in P.PARAMS],
            "elements": {
                "adapters": self.adapter_names,
                "adapter_components": ADAPTER_COMPONENTS,
                "wedges": self.wedge_names,
                "wedge_components": WEDGE_COMPONENTS,
                "wheels": self.wheel_names,
                "wheel_components": WHEEL_COMPONENTS,
                "bowls": self.bowl_names,
                "bowl_components": BOWL_COMPONENTS,
                "side_bearers": self.side_bearer_names,
                "side_bearer_components": SIDE_BEARER_COMPONENTS,
                "names": self.element_names(),
            },
            "gravity": G_ACC,
        }
