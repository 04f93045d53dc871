"""
A picture of the machine for rerun: three discs, two torsion springs, the twist exaggerated.

Face-on discs: J1 (engine + gearbox, with the flywheel), J2 (the vehicle
reduced to the propeller shaft) and Jn (the absorber). Each has a grey rest
mark (straight up) and a coloured radial mark turned by

    scale · (φ − φ_steady)

where φ_steady is the disc's steady rotation: a moving quadratic fit of its
own angle over WINDOW seconds (a Savitzky–Golay smoothing; a quadratic, so
a run-up's acceleration leaves no offset). The marks thus show the vibration
only; the mean wind-up of the shaft (Mg/C, tenths of a radian) is in the
torque readout, not in the marks. The springs are drawn side-on as torsion
bars, C between J1 and J2 and Cn between J1 and Jn, with three painted
generator lines: each end of a line turns with its disc's mark, so a twisted
bar shows its lines running slanted, as they would on a twisted rubber bar.
The factor `scale` (a 1-2-5 step, chosen so the largest vibration reads
about 0.8 rad) is shown as 'twist ×N'.

Entity paths under ``schematic/`` (2-D coordinates, y pointing down):
discs, rest_marks, bars (static outlines), labels (static names),
marks (3 strips: J1, J2, Jn), springs (6 strips: C's 3 lines then Cn's),
readout (labels: shaft and absorber torque), scale (the 'twist ×N' label).
All time-varying ones are logged with send_columns on sim_time.

The picture is a Machine (discs, bars, where the names go): PAPER is the
three-mass car's above; chain_schematic.py lays one out for a described
drivetrain (any number of discs), which the same Schematic draws.
"""

from dataclasses import dataclass
import math
import time

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
import rerun as rr
from scipy.signal import savgol_coeffs, savgol_filter

SCHEMATIC_ROOT = 'schematic'
SIM_TIME = 'sim_time'
#: Seconds of the moving fit that defines each disc's steady rotation.
WINDOW = 0.25
#: Largest drawn vibration angle the automatic scale aims at, rad.
TARGET_ANGLE = 0.8
#: Frames of the picture per simulated second.
RATE = 30.0

# Geometry: centre, radius and colour of each disc (J1, J2, Jn).
DISCS = (
    ('J1 engine + gearbox', (0.0, 0.0), 1.0, (240, 150, 40)),
    ('J2 vehicle (prop shaft)', (5.2, 0.0), 1.6, (70, 130, 230)),
    ('Jn absorber', (0.0, 3.7), 0.7, (60, 170, 80)),
)
# Torsion bars: (name, start, end, half width, disc index at start, at end).
BARS = (
    ('C shaft', (1.0, 0.0), (3.6, 0.0), 0.28, 0, 1),
    ('Cn absorber spring', (0.0, 1.0), (0.0, 3.0), 0.2, 0, 2),
)
#: Phases of the painted generator lines on each bar, rad (all face the viewer).
STRIPE_PHASES = (-0.6, 0.0, 0.6)
STRIPE_POINTS = 24
#: What a 2-D view should show (x range, y range).
BOUNDS = ((-2.6, 7.2), (-2.9, 5.2))
#: Where the names of the discs and bars go (J1, J2, Jn, C, Cn).
LABEL_POSITIONS = ((0.0, -1.45), (5.2, -2.0), (0.0, 4.75), (2.3, 0.65), (-1.55, 2.0))
READOUT_POSITIONS = ((2.3, -0.9), (1.45, 2.0))
SCALE_POSITION = (2.6, -2.45)


@dataclass(frozen=True)
class Machine:
    """
    The geometry of a picture: discs, torsion bars, rigid links, where the texts go.

    discs: (name, centre, radius, colour); bars: (name, start, end, half
    width, disc at start, disc at end); bar_colors: each bar's lines' colour;
    links: (start, end) of static lines (rigid couplings: gears); bounds:
    (x range, y range) a 2-D view shows.
    """

    discs: tuple
    bars: tuple
    bar_colors: tuple
    label_positions: tuple
    readout_positions: tuple
    scale_position: tuple
    bounds: tuple
    links: tuple = ()


#: The paper's three-mass car.
PAPER = Machine(DISCS, BARS, ((240, 150, 40), (60, 170, 80)), LABEL_POSITIONS,
                READOUT_POSITIONS, SCALE_POSITION, BOUNDS)


def time_column(times):
    """
    Return an rr.TimeColumn on sim_time for times in seconds.

    The times are rounded to whole nanoseconds (rerun keeps durations as
    integer ns; rounding, not truncating, keeps 0.009 s at 9 000 000 ns).
    """
    nanos = np.rint(np.asarray(times, dtype=float) * 1e9).astype(np.int64)
    return rr.TimeColumn(SIM_TIME, duration=nanos.astype('timedelta64[ns]'))


def steady_rotation(times, angle, window=WINDOW):
    """
    Return the steady part of an angle: a moving quadratic fit over `window` s.

    Savitzky–Golay of order 2 (polynomial fits at the ends); with fewer
    samples than a window, one quadratic fit over all of them.
    """
    times = np.asarray(times, dtype=float)
    angle = np.asarray(angle, dtype=float)
    if angle.size < 3:
        return angle.copy()
    dt = float(np.median(np.diff(times))) if times.size > 1 else 0.0
    samples = _window_samples(dt, window) if dt > 0 else angle.size + 1
    if samples > angle.size:
        shifted = times - times[0]
        return np.polyval(np.polyfit(shifted, angle, 2), shifted)
    return savgol_filter(angle, samples, 2, mode='interp')


def vibration(times, angle, window=WINDOW):
    """Return angle − steady_rotation(angle): what the marks show, rad."""
    return np.asarray(angle, dtype=float) - steady_rotation(times, angle, window)


def choose_scale(peak, target=TARGET_ANGLE):
    """Return the 1-2-5 factor N >= 1 with N·peak <= target (1 for no vibration)."""
    if not math.isfinite(peak) or peak <= 0.0:
        return 1
    wanted = target / peak
    if wanted < 1.0:
        return 1
    decade = 10 ** math.floor(math.log10(wanted))
    for step in (5, 2, 1):
        if step * decade <= wanted:
            return int(step * decade)
    return int(decade)


def circle(center, radius, points=65):
    """Return a closed polyline (points, 2) of a circle."""
    angle = np.linspace(0.0, 2.0 * np.pi, points)
    return np.column_stack([center[0] + radius * np.sin(angle),
                            center[1] - radius * np.cos(angle)])


def mark(center, radius, angle):
    """Return the 2 points of a disc's radial mark, turned clockwise by `angle` from up."""
    return np.array([center, (center[0] + radius * math.sin(angle),
                              center[1] - radius * math.cos(angle))])


def bar_outline(start, end, half_width):
    """Return the closed outline (5, 2) of a bar from start to end."""
    p0, p1 = np.asarray(start, float), np.asarray(end, float)
    axis = (p1 - p0) / np.linalg.norm(p1 - p0)
    normal = np.array([-axis[1], axis[0]])
    return np.array([p0 + half_width * normal, p1 + half_width * normal,
                     p1 - half_width * normal, p0 - half_width * normal,
                     p0 + half_width * normal])


def stripes(start, end, half_width, angle_start, angle_end):
    """
    Return the painted lines (3, STRIPE_POINTS, 2) of a torsion bar twisted between its ends.

    A line at phase φ on a bar of radius r turned by θ(s) (linear along the
    bar from angle_start to angle_end) is seen at lateral offset r·sin(θ+φ).
    """
    p0, p1 = np.asarray(start, float), np.asarray(end, float)
    axis = p1 - p0
    normal = np.array([-axis[1], axis[0]]) / np.linalg.norm(axis)
    s = np.linspace(0.0, 1.0, STRIPE_POINTS)
    theta = angle_start + (angle_end - angle_start) * s
    lines = []
    for phase in STRIPE_PHASES:
        offset = half_width * np.sin(theta + phase)
        lines.append(p0 + s[:, None] * axis + offset[:, None] * normal)
    return np.array(lines)


def frame_geometry(deviations, scale, machine=PAPER):
    """
    Return (marks (discs, 2, 2), springs (3 · bars, STRIPE_POINTS, 2)) for one frame.

    deviations: the vibration angle of each disc (J1, J2, Jn for the
    paper's car), rad; scale: the factor.
    """
    drawn = [scale * float(d) for d in deviations]
    marks = np.array([mark(center, radius, a)
                      for (_, center, radius, _), a in zip(machine.discs, drawn)])
    if not machine.bars:
        return marks, np.empty((0, STRIPE_POINTS, 2))
    springs = np.concatenate([stripes(p0, p1, w, drawn[i], drawn[j])
                              for _, p0, p1, w, i, j in machine.bars])
    return marks, springs


def scale_label(scale):
    """Return the text shown for the exaggeration factor."""
    return f'twist ×{scale:g} (marks, bars: angle − steady rotation)'


def readouts(shaft_torque, absorber_torque):
    """Return the two readout labels of a frame."""
    shaft = '' if shaft_torque is None else f'M = {shaft_torque:.1f} N·m'
    absorber = '' if absorber_torque is None else f'Cn: {absorber_torque:.1f} N·m'
    return [shaft, absorber]


class Schematic:
    """
    Log the machine picture: static parts once, frames at `rate` per simulated second.

    scale: the exaggeration factor, or None to choose it from the data
    (log_run: from the whole run; stream: from the first 2·window seconds,
    then lowered a 1-2-5 step whenever a mark would pass 1.5 × TARGET_ANGLE).
    """

    def __init__(self, rate=RATE, scale=None, window=WINDOW, machine=PAPER):
        """Set the frame rate (1/s), the factor (None: automatic), the fit window (s)."""
        self.machine = machine
        self.rate = float(rate)
        self.window = float(window)
        self.scale = scale
        self._fixed = scale is not None
        self._logged_scale = None
        self._next_frame = None
        self._history = None

    def forget_sent_scale(self):
        """Send the 'twist ×N' label again with the next frame (a new sink)."""
        self._logged_scale = None

    def log_static(self, recording):
        """Log the discs, rest marks, bar outlines and names (static)."""
        root, m = SCHEMATIC_ROOT, self.machine
        recording.log(f'{root}/discs', rr.LineStrips2D(
            [circle(c, r) for _, c, r, _ in m.discs], colors=[d[3] for d in m.discs],
            radii=0.03), static=True)
        recording.log(f'{root}/rest_marks', rr.LineStrips2D(
            [mark(c, r, 0.0) for _, c, r, _ in m.discs], colors=[(120, 120, 120)],
            radii=0.015), static=True)
        recording.log(f'{root}/bars', rr.LineStrips2D(
            [bar_outline(p0, p1, w) for _, p0, p1, w, _, _ in m.bars],
            colors=[(170, 170, 170)], radii=0.02), static=True)
        if m.links:
            recording.log(f'{root}/links', rr.LineStrips2D(
                [np.array(link, float) for link in m.links], colors=[(150, 150, 150)],
                radii=0.05), static=True)
        names = [d[0] for d in m.discs] + [b[0] for b in m.bars]
        recording.log(f'{root}/labels', rr.Points2D(
            m.label_positions, labels=names, radii=0.01, colors=[(200, 200, 200)],
            show_labels=True), static=True)
        recording.log(f'{root}/marks', rr.LineStrips2D.from_fields(
            colors=[d[3] for d in m.discs], radii=0.06), static=True)
        recording.log(f'{root}/springs', rr.LineStrips2D.from_fields(
            colors=[c for c in m.bar_colors for _ in STRIPE_PHASES], radii=0.03), static=True)
        if m.readout_positions:
            recording.log(f'{root}/readout', rr.Points2D.from_fields(
                positions=m.readout_positions, radii=0.01, colors=[(230, 230, 230)],
                show_labels=True), static=True)
        recording.log(f'{root}/scale', rr.Points2D.from_fields(
            positions=[m.scale_position], radii=0.01, colors=[(250, 220, 120)],
            show_labels=True), static=True)

    # -- frames ----------------------------------------------------------------
    def send_frames(self, recording, times, deviations, shaft_torque=None,
                    absorber_torque=None):
        """Log frames at `times` (s) for deviations (discs, n) with the current scale."""
        n = len(times)
        if n == 0:
            return 0
        marks, springs = [], []
        for k in range(n):
            m, s = frame_geometry(deviations[:, k], self.scale, self.machine)
            marks.extend(m)
            springs.extend(s)
            time.sleep(0)
        index = [time_column(times)]
        root = SCHEMATIC_ROOT
        recording.send_columns(f'{root}/marks', indexes=index,
                               columns=rr.LineStrips2D.columns(strips=marks).partition(
                                   [len(self.machine.discs)] * n))
        time.sleep(0)  # a live sender yields the GIL between sends (see viz/live.py)
        if springs:
            recording.send_columns(f'{root}/springs', indexes=index,
                                   columns=rr.LineStrips2D.columns(strips=springs).partition(
                                       [len(springs) // n] * n))
        if shaft_torque is not None or absorber_torque is not None:
            labels = []
            for k in range(n):
                labels.extend(readouts(None if shaft_torque is None else shaft_torque[k],
                                       None if absorber_torque is None else absorber_torque[k]))
            recording.send_columns(f'{root}/readout', indexes=index,
                                   columns=rr.Points2D.columns(labels=labels).partition(
                                       [2] * n))
        if self.scale != self._logged_scale:
            recording.send_columns(f'{root}/scale', indexes=[time_column(times[:1])],
                                   columns=rr.Points2D.columns(
                                       labels=[scale_label(self.scale)]))
            self._logged_scale = self.scale
        return n

    def frame_indices(self, times):
        """Return the indices of the samples that start a frame (every 1/rate s)."""
        times = np.asarray(times, dtype=float)
        if times.size == 0:
            return np.zeros(0, dtype=int)
        step = 1.0 / self.rate
        start = times[0] if self._next_frame is None else self._next_frame
        targets = np.arange(start, times[-1] + 1e-12, step)
        indices = np.unique(np.clip(np.searchsorted(times, targets - 1e-9), 0, times.size - 1))
        return indices

    def log_run(self, recording, times, engine_angle, vehicle_angle, absorber_angle,
                shaft_torque=None, absorber_torque=None):
        """Log the static parts and the whole run's frames (offline); return the frame count."""
        return self.log_angles(recording, times, (engine_angle, vehicle_angle, absorber_angle),
                               shaft_torque, absorber_torque)

    def log_angles(self, recording, times, angles, shaft_torque=None, absorber_torque=None):
        """As log_run, for the angles of every disc of the machine, in its order."""
        times = np.asarray(times, dtype=float)
        deviations = np.array([vibration(times, a, self.window) for a in angles])
        if self.scale is None:
            dt = float(np.median(np.diff(times))) if times.size > 1 else 1.0
            edge = int(self.window / dt) if dt > 0 else 0
            inner = deviations[:, edge:deviations.shape[1] - edge]
            if inner.size == 0:
                inner = deviations
            self.scale = choose_scale(float(np.percentile(np.abs(inner), 99.9)))
        self.log_static(recording)
        self._next_frame = None
        keep = self.frame_indices(times)
        return self.send_frames(
            recording, times[keep], deviations[:, keep],
            None if shaft_torque is None else np.asarray(shaft_torque, float)[keep],
            None if absorber_torque is None else np.asarray(absorber_torque, float)[keep])

    def stream(self, recording, times, engine_angle, vehicle_angle, absorber_angle,
               shaft_torque=None, absorber_torque=None):
        """Log the frames of one live batch of the paper's car (stream_angles)."""
        return self.stream_angles(recording, times,
                                  (engine_angle, vehicle_angle, absorber_angle),
                                  shaft_torque, absorber_torque)

    def stream_angles(self, recording, times, angles, shaft_torque=None,
                      absorber_torque=None):
        """
        Log the frames of one live batch, half a window behind its newest sample.

        A frame needs the window centred on it, so frames trail the newest
        data by window/2; they are logged at their own sim_time, in step with
        the plots, with log_run's fit (the same Savitzky–Golay weights, one
        dot product per disc and frame). Returns the number of frames logged
        (none until the scale is chosen).
        """
        n = len(times)
        if n == 0:
            return 0
        nan = np.full(n, np.nan)
        discs = len(angles)
        new = np.array([times, *angles,
                        nan if shaft_torque is None else shaft_torque,
                        nan if absorber_torque is None else absorber_torque], dtype=float)
        if self._history is not None and new[0, 0] <= self._history[0, -1]:
            self._history = None  # time went back (a reset or a new run): start over
            self._next_frame = None
        history = new if self._history is None else np.concatenate([self._history, new], 1)
        self._history = history
        if history.shape[1] < 5:
            return 0
        t = history[0]
        length = _window_samples(float(np.median(np.diff(t[-min(t.size, 64):]))), self.window)
        half = length // 2
        if t.size < length:
            return 0
        weights = _weights(length)
        centres = np.arange(half, t.size - half)
        if self.scale is None:
            if t[-1] - t[0] < 2.0 * self.window:
                return 0
            windows = [sliding_window_view(a, length) for a in history[1:1 + discs]]
            peak = max(float(np.max(np.abs(a[half:t.size - half] - w @ weights)))
                       for a, w in zip(history[1:1 + discs], windows))
            self.scale = choose_scale(peak)
        if self._next_frame is not None:
            centres = centres[t[centres] >= self._next_frame - 1e-9]
        frames = centres[self.frame_indices(t[centres])] if centres.size else centres
        if frames.size:
            deviations = np.empty((discs, frames.size))
            for row in range(discs):
                angle = history[1 + row]
                for j, k in enumerate(frames):
                    window = angle[k - half:k + half + 1] - angle[k]
                    deviations[row, j] = -float(window @ weights)
            peak = float(np.max(np.abs(deviations))) * self.scale
            if not self._fixed and peak > 1.5 * TARGET_ANGLE and self.scale > 1:
                self.scale = choose_scale(peak / self.scale)
            self._next_frame = t[frames[-1]] + 1.0 / self.rate
            torques = history[1 + discs:3 + discs, frames]
            self.send_frames(recording, t[frames], deviations,
                             None if np.all(np.isnan(torques[0])) else torques[0],
                             None if np.all(np.isnan(torques[1])) else torques[1])
        first_needed = t.size - 2 * length
        if self._next_frame is not None:
            first_needed = min(first_needed, int(np.searchsorted(t, self._next_frame)) - half)
        self._history = history[:, max(0, first_needed):]
        return int(frames.size)


def _window_samples(dt, window):
    """Return the odd number of samples (>= 5) of a fit window at sample interval dt."""
    samples = int(round(window / dt)) if dt > 0 else 5
    return max(5, samples | 1)


_WEIGHTS = {}


def _weights(length):
    """Return the centred quadratic Savitzky–Golay weights of `length` samples (cached)."""
    weights = _WEIGHTS.get(length)
    if weights is None:
        weights = _WEIGHTS[length] = savgol_coeffs(length, 2, use='dot')
    return weights
