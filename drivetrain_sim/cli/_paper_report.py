"""`drivetrain-sim paper`: the table and the figures of the reproduction."""

import os

from ..sizing.paper import PROGRAM, exact_run, run_program


def rows(result):
    """(quantity, paper, rkfixed, exact, steady, why) for each result the paper states."""
    w, wo = result['with_absorber'], result['without_absorber']
    d, paper = result['derived'], result['paper']
    rk, ex, ss = w['rkfixed'], w['exact'], w['steady_state']
    return [
        ('K_y, dynamic factor (with absorber)', paper['dynamic_factor'],
         rk['dynamic_factor'], ex['dynamic_factor'], ss['dynamic_factor'],
         "the paper's 1.05 is the steady factor (p + amplitude)/p; over the first second "
         'the start from rest adds the free modes, which no damping removes'),
        ('phi1 amplitude, rad (with absorber)', paper['phi1_amplitude'],
         rk['phi1_peak'], ex['phi1_peak'], ss['phi1_amplitude'],
         "0.1 is the program's peak over 1 s, start transient included; sampled every 5 ms "
         'it misses the peaks, and RK4 at ~1 rad a step is off too; steady it is 10x smaller'),
        ('phin amplitude, rad (with absorber)', paper['phin_amplitude'],
         rk['phin_peak'], ex['phin_peak'], ss['phin_amplitude'],
         "0.5 is the program's peak over 1 s (transient included); steady it is about half"),
        ('phi2 amplitude, rad (with absorber)', paper['phi2_amplitude'],
         rk['phi2_peak'], ex['phi2_peak'], ss['phi2_amplitude'],
         "the printed 2.5 lost a factor 1e-4: the program's peak is 2.6e-4 rad"),
        ('Cn, N*m/rad (optimum)', paper['absorber_stiffness'], PROGRAM['k'], PROGRAM['k'],
         PROGRAM['k'], 'as printed; sqrt(Cn/Jn) = %.1f rad/s tunes the absorber near w = 196'
         % d['absorber_frequency']),
        ('Jn, N*m*s^2 (optimum)', paper['absorber_inertia'], PROGRAM['r'], PROGRAM['r'],
         PROGRAM['r'], 'erratum: the program uses r = 0.005; 5e-2 would tune it to 63 rad/s'),
        ('resonance frequency, rad/s', paper['resonance_frequency'], PROGRAM['w'],
         d['natural_frequencies_without_absorber'][0], d['shaft_frequency_sqrt_C_over_J1'],
         'exact: two-mass natural frequency sqrt(C(1/J1+1/J2)); last column sqrt(C/J1) '
         '(erratum: the paper prints sqrt(J1/C)); with the absorber the modes move to '
         + ' and '.join('%.1f' % f for f in d['natural_frequencies_with_absorber'])),
        ('shaft torque max, N*m (without absorber)', None, wo['rkfixed']['shaft_torque_max'],
         wo['exact']['shaft_torque_max'],
         PROGRAM['p'] + wo['steady_state']['shaft_torque_amplitude'],
         'the paper shows only a growing curve (Figure 5); 0.8 rad/s from resonance the '
         'amplitude beats up over 7.6 s; RK4 at 200 steps damps it numerically'),
    ]


def table(result):
    """Format the reproduction as a fixed-width text table."""
    header = ('quantity', 'paper', 'rkfixed', 'exact', 'steady', 'why they differ')
    lines = ['%-42s %10s %11s %11s %11s  %s' % header]
    for name, paper, rk, ex, ss, why in rows(result):
        cells = ['%10s' % ('-' if paper is None else '%.4g' % paper)]
        cells += ['%11.4g' % v for v in (rk, ex, ss)]
        lines.append('%-42s %s  %s' % (name, ' '.join(cells), why))
    lines.append('')
    lines.append('rkfixed: Figure 4 as printed (RK4, 200 steps over 1 s); '
                 'exact: matrix-exponential solution, peaks over 0..1 s sampled every 0.1 ms; '
                 'steady: forced response at w = 196 rad/s. Shaft torques include p = 200 N*m.')
    return '\n'.join(lines)


#: The files plot() writes: Figure 5 (without the absorber) and Figure 6 (with).
FILES = ('figure5.png', 'figure6.png')


def plot(directory):
    """Write figure5.png (without absorber) and figure6.png (with), as in the paper."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    os.makedirs(directory, exist_ok=True)
    paths = []
    for name, with_absorber in zip(FILES, (False, True)):
        u = run_program(with_absorber)
        o = exact_run(with_absorber)
        panels = [('M, shaft torque [N·m]', u[:, 0], PROGRAM['c'] * (u[:, 1] - u[:, 3])
                   + PROGRAM['p'], o.shaft_torque + PROGRAM['p']),
                  ('φ1, engine + gearbox [rad]', u[:, 0], u[:, 1], o.engine_angle)]
        if with_absorber:
            panels += [('φn, absorber [rad]', u[:, 0], u[:, 5], o.absorber_angle),
                       ('φ2, vehicle [rad]', u[:, 0], u[:, 3], o.vehicle_angle)]
        fig, axes = plt.subplots(len(panels), 1, figsize=(8, 2.4 * len(panels)), sharex=True)
        for ax, (label, t, program, exact) in zip(axes, panels):
            ax.plot(o.time, exact, lw=0.6, label='exact (matrix exponential)')
            ax.plot(t, program, '.-', ms=2, lw=0.5, label='Figure 4 program (rkfixed, 200 steps)')
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(loc='upper left', fontsize=8)
        axes[-1].set_xlabel('t, time [s]')
        title = 'with the dynamic absorber (Figure 6)' if with_absorber else \
            'without the absorber (Figure 5)'
        fig.suptitle(f'GAZ drivetrain at w = 196 rad/s, {title}')
        fig.tight_layout()
        path = os.path.join(directory, name)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
