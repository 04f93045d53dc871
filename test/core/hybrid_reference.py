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
"""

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


class Reference:
    """The car's equations at a load Tl, the mean torque Mg and the engagement held per span."""

    def __init__(self, load_torque):
        """Hold Tl (N·m)."""
        self.mg, self.tl = 0.0, load_torque

    def engine(self, theta):
        return self.mg + AMPLITUDE * math.cos(ORDER * theta)

    def parts(self, y):
        te = self.engine(y[0])
        t1 = K1 * (y[0] - y[2]) + D1 * (y[1] - y[3])
        twist, rate = y[4] / RF - y[6], y[5] / RF - y[7]
        tp = lash_torque(twist, rate)
        return te, t1, twist, rate, tp

    def holding(self, y):
        """Return the clutch torque that keeps w = 0 (flywheel and gearbox as one)."""
        te, t1, twist, rate, tp = self.parts(y)
        acc = (t1 - tp / (RF * RG)) / (JF + JG / (RG * RG))
        return t1 - JF * acc

    def rhs(self, mode, engagement):
        def f(_, y):
            te, t1, twist, rate, tp = self.parts(y)
            tc_spring, _ = lash_spring(twist)
            if mode == 0:
                acc_f = (t1 - tp / (RF * RG)) / (JF + JG / (RG * RG))
                acc_o = acc_f / RG
                clutch, slip_power = None, 0.0
            else:
                clutch = mode * engagement * CAPACITY
                acc_f = (t1 - clutch) / JF
                acc_o = (RG * clutch - tp / RF) / JG
                slip_power = clutch * (y[3] - RG * y[5])
            acc_v = (tp - self.tl) / JV
            damping = D1 * (y[1] - y[3]) ** 2 + (tp - tc_spring) * rate
            return [y[1], (te - t1) / JE, y[3], acc_f, y[5], acc_o, y[7], acc_v,
                    te * y[1], self.tl * y[7], damping, slip_power]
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
        y = np.concatenate([np.asarray(y0, float), np.zeros(4)])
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
        out = np.empty((len(times), 12))
        modes = np.empty(len(times))
        for k, t in enumerate(times):
            for mode, sol in reversed(pieces):
                if sol.t[0] <= t <= sol.t[-1] + 1e-15:
                    out[k] = sol.sol(min(t, sol.t[-1]))
                    modes[k] = mode
                    break
        return out, modes

    def energy(self, y):
        """Kinetic plus spring energy of states (…, 12)."""
        kinetic = 0.5 * (JE * y[..., 1] ** 2 + JF * y[..., 3] ** 2 + JG * y[..., 5] ** 2
                         + JV * y[..., 7] ** 2)
        twist = y[..., 4] / RF - y[..., 6]
        spring = np.array([lash_spring(t)[1] for t in np.ravel(twist)]).reshape(twist.shape)
        return kinetic + 0.5 * K1 * (y[..., 0] - y[..., 2]) ** 2 + spring
