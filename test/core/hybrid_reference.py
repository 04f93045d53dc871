"""
An independent reference of a car with a clutch, a gearbox and backlash: DOP853 with events.

Written from the equations alone (docs/model.md, "Clutch, backlash,
gearbox"), not from the stepper: four bodies, the engine (θe), the
flywheel (θf), the gearbox reduced to its output shaft (θo: the input
shaft turns RG times as fast, its inertia reduced by RG²) and the vehicle
(θv); the dual-mass flywheel spring between engine and flywheel, the
clutch between flywheel and input shaft (slip w = ωf − RG·ωo), the
propeller shaft with backlash behind the final drive RF (twist
t = θo/RF − θv). The clutch's mode (stuck, slipping ±) is a state of the
integration, changed at located events (w = 0; holding torque = static
limit); the backlash's kinks are events too, so every piece is integrated
smoothly. Four quadratures ride along for the energy balance: engine work,
load work, damper and backlash dissipation, slip dissipation.

With a pendulum absorber on the flywheel (Reference(…, pendulum=Pendulum(…)))
its swing φ and φ' are two more states (after the quadratures), integrated
from the circular-path pendulum's Lagrange equations as written in the
literature, with the flywheel's (stuck: the flywheel and the gearbox as one)
equation solved together with the swing's, a 2×2 mass matrix at every
evaluation:

    [J + m(R² + r² + 2Rr cos φ)]·θ'' + m(r² + Rr cos φ)·φ'' − m R r sin φ·(2θ'φ' + φ'²) = T
    m(r² + Rr cos φ)·θ'' + m r²·φ'' + m R r θ'² sin φ = −c φ' − Ms(φ)

with R = n² r and Ms the elastic stops beyond ±travel; the swing's damping
joins the damper quadrature, its kinetic and stop energy the stored energy.
The excitation may be several orders (orders=((n, amplitude), …)).
"""

from dataclasses import dataclass

import math

import numpy as np
from scipy.integrate import solve_ivp

JE, JF, JIN, JOUT, JV = 0.14, 0.10, 0.006, 0.010, 20.0
K1, D1 = 600.0, 2.0              # dual-mass flywheel
RG, RF = 3.5, 3.9                # first gear, final drive
KP, DP, LASH = 3000.0, 2.0, 0.02  # propeller shaft (vehicle side) and its total lash
CAPACITY, PEAK = 250.0, 1.3      # clutch
ORDER, AMPLITUDE = 2.0, 20.0     # engine excitation
JG = JIN * RG * RG + JOUT        # the gearbox at its output shaft


def lash_torque(t, rate):
    """ElastoBacklash: the propeller shaft's torque at twist t, rate t' (vehicle side)."""
    half = 0.5 * LASH
    td = DP * rate
    if t > half:
        tc = KP * (t - half)
        return 0.0 if tc + td <= 0.0 else tc + min(tc, td)
    if t < -half:
        tc = KP * (t + half)
        return 0.0 if tc + td >= 0.0 else tc + max(tc, td)
    return 0.0


def lash_spring(t):
    """Return the spring's own torque τc (0 in the gap) and its energy."""
    half = 0.5 * LASH
    over = t - half if t > half else t + half if t < -half else 0.0
    return KP * over, 0.5 * KP * over * over


@dataclass(frozen=True)
class Pendulum:
    """Pendulums of total mass m (kg), length r (m), tuned order n, on the flywheel."""

    mass: float = 1.0
    length: float = 0.02
    order: float = 2.0
    damping: float = 0.002
    travel: float = 0.8
    stop_stiffness: float = 2000.0

    def stop(self, phi):
        """Return the stops' torque on the swing and their energy."""
        over = abs(phi) - self.travel
        if over <= 0.0:
            return 0.0, 0.0
        k = self.stop_stiffness
        return math.copysign(k * over, phi), 0.5 * k * over * over

    def accelerations(self, inertia, torque, omega, phi, dphi):
        """Return (θ'', φ'') of a host of inertia J under torque T (the two equations above)."""
        m, r = self.mass, self.length
        big = self.order ** 2 * r
        a11 = inertia + m * (big * big + r * r + 2.0 * big * r * math.cos(phi))
        a12 = m * (r * r + big * r * math.cos(phi))
        a22 = m * r * r
        f1 = torque + m * big * r * math.sin(phi) * (2.0 * omega * dphi + dphi * dphi)
        f2 = -m * big * r * omega * omega * math.sin(phi) - self.damping * dphi \
            - self.stop(phi)[0]
        det = a11 * a22 - a12 * a12
        return (a22 * f1 - a12 * f2) / det, (a11 * f2 - a12 * f1) / det

    def energy(self, omega, phi, dphi):
        """Return the masses' kinetic energy ½ m |R e_θ + r e_(θ+φ)|'² and the stops'."""
        m, r = self.mass, self.length
        big = self.order ** 2 * r
        w = omega + dphi
        kinetic = 0.5 * m * (big * big * omega * omega + r * r * w * w
                             + 2.0 * big * r * omega * w * np.cos(phi))
        over = np.maximum(np.abs(phi) - self.travel, 0.0)
        return kinetic + 0.5 * self.stop_stiffness * over * over


class Reference:
    """The car's equations at a load Tl, the mean torque Mg and the engagement held per span."""

    def __init__(self, load_torque, pendulum=None, orders=((ORDER, AMPLITUDE),)):
        """Hold Tl (N·m), the flywheel's Pendulum (None: none) and the orders (n, N·m)."""
        self.mg, self.tl = 0.0, load_torque
        self.pendulum, self.orders = pendulum, tuple(orders)
        self.size = 14 if pendulum is not None else 12

    def engine(self, theta):
        return self.mg + sum(a * math.cos(n * theta) for n, a in self.orders)

    def parts(self, y):
        te = self.engine(y[0])
        t1 = K1 * (y[0] - y[2]) + D1 * (y[1] - y[3])
        twist, rate = y[4] / RF - y[6], y[5] / RF - y[7]
        tp = lash_torque(twist, rate)
        return te, t1, twist, rate, tp

    def holding(self, y):
        """Return the clutch torque that keeps w = 0 (flywheel and gearbox as one)."""
        te, t1, twist, rate, tp = self.parts(y)
        if self.pendulum is not None:
            # The gearbox's side: JG·θo'' = RG·τ − Tp/RF with θo'' = θf''/RG.
            acc, _ = self.pendulum.accelerations(JF + JG / (RG * RG), t1 - tp / (RF * RG),
                                                 y[3], y[12], y[13])
            return JG * acc / (RG * RG) + tp / (RF * RG)
        acc = (t1 - tp / (RF * RG)) / (JF + JG / (RG * RG))
        return t1 - JF * acc

    def rhs(self, mode, engagement):
        def f(_, y):
            te, t1, twist, rate, tp = self.parts(y)
            tc_spring, _ = lash_spring(twist)
            p = self.pendulum
            swing = []
            if mode == 0:
                if p is None:
                    acc_f = (t1 - tp / (RF * RG)) / (JF + JG / (RG * RG))
                else:
                    acc_f, acc_p = p.accelerations(JF + JG / (RG * RG), t1 - tp / (RF * RG),
                                                   y[3], y[12], y[13])
                acc_o = acc_f / RG
                clutch, slip_power = None, 0.0
            else:
                clutch = mode * engagement * CAPACITY
                if p is None:
                    acc_f = (t1 - clutch) / JF
                else:
                    acc_f, acc_p = p.accelerations(JF, t1 - clutch, y[3], y[12], y[13])
                acc_o = (RG * clutch - tp / RF) / JG
                slip_power = clutch * (y[3] - RG * y[5])
            acc_v = (tp - self.tl) / JV
            damping = D1 * (y[1] - y[3]) ** 2 + (tp - tc_spring) * rate
            if p is not None:
                damping += p.damping * y[13] ** 2
                swing = [y[13], acc_p]
            return [y[1], (te - t1) / JE, y[3], acc_f, y[5], acc_o, y[7], acc_v,
                    te * y[1], self.tl * y[7], damping, slip_power] + swing
        return f

    def events(self, mode, engagement):
        half = 0.5 * LASH

        def kink(i):
            def e(_, y):
                twist, rate = y[4] / RF - y[6], y[5] / RF - y[7]
                td = DP * rate
                side = 1 if i < 3 else -1
                tc = KP * (twist - side * half)
                return (side * twist - half, tc + td, td - tc)[i % 3]
            e.terminal = True
            return e
        found = [kink(i) for i in range(6)]
        if mode == 0:
            def unstick(_, y):
                return abs(self.holding(y)) - PEAK * engagement * CAPACITY
        else:
            def unstick(_, y):
                return y[3] - RG * y[5]
        unstick.terminal = True
        return found + [unstick]

    def next_mode(self, mode, y, engagement):
        """Return the clutch's mode after an event (or at the start of a span)."""
        w = y[3] - RG * y[5]
        static = PEAK * engagement * CAPACITY
        if mode == 0:
            tau = self.holding(y)
            return 0 if abs(tau) <= static else int(math.copysign(1, tau))
        if mode * w > 1e-9:
            return mode
        tau = self.holding(y)
        return 0 if abs(tau) <= static else int(math.copysign(1, tau))

    def run(self, y0, spans, rtol=1e-11, atol=1e-11):
        """
        Integrate over spans [(t0, t1, engagement, Mg)]; return (mode, solution) pieces.

        y0: θe, ωe, θf, ωf, θo, ωo, θv, ωv; the quadratures start at 0.
        """
        y = np.concatenate([np.asarray(y0, float), np.zeros(self.size - 8)])
        w = y[3] - RG * y[5]
        mode = 1 if w > 0 else -1 if w < 0 else 0
        pieces = []
        for t0, t1, e, self.mg in spans:
            t = t0
            mode = self.next_mode(mode, y, e)
            while t < t1 - 1e-15:
                # An event just passed (its function 0 at the start) is not watched at once.
                events = [g for g in self.events(mode, e) if abs(g(t, y)) > 1e-9]
                sol = solve_ivp(self.rhs(mode, e), (t, t1), y, method='DOP853', rtol=rtol,
                                atol=atol, events=events, dense_output=True)
                pieces.append((mode, sol))
                t, y = sol.t[-1], sol.y[:, -1].copy()
                if sol.status != 1:
                    continue
                if mode == 0:
                    if abs(abs(self.holding(y)) - PEAK * e * CAPACITY) < 1e-6:
                        mode = int(math.copysign(1, self.holding(y)))
                elif abs(y[3] - RG * y[5]) < 1e-8:
                    mode = self.next_mode(mode, y, e)
                    if mode == 0:
                        # Stuck: the two sides turn as one, their momentum kept.
                        wf = (JF * y[3] + JG * y[5] / RG) / (JF + JG / (RG * RG))
                        y[3], y[5] = wf, wf / RG
        return pieces

    def sample(self, pieces, times):
        """Return the states (len(times), 12) and the clutch mode at `times`."""
        out = np.empty((len(times), self.size))
        modes = np.empty(len(times))
        for k, t in enumerate(times):
            for mode, sol in reversed(pieces):
                if sol.t[0] <= t <= sol.t[-1] + 1e-15:
                    out[k] = sol.sol(min(t, sol.t[-1]))
                    modes[k] = mode
                    break
        return out, modes

    def energy(self, y):
        """Kinetic plus spring energy of states (…, 12), the pendulum's with it (…, 14)."""
        kinetic = 0.5 * (JE * y[..., 1] ** 2 + JF * y[..., 3] ** 2 + JG * y[..., 5] ** 2
                         + JV * y[..., 7] ** 2)
        twist = y[..., 4] / RF - y[..., 6]
        spring = np.array([lash_spring(t)[1] for t in np.ravel(twist)]).reshape(twist.shape)
        if self.pendulum is not None:
            spring = spring + self.pendulum.energy(y[..., 3], y[..., 12], y[..., 13])
        return kinetic + 0.5 * K1 * (y[..., 0] - y[..., 2]) ** 2 + spring
