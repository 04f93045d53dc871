"""
The lockstep follower: external mode (use_sim_time), where /clock drives the physics.

Each /clock message advances the physics to its time (whole steps, in
chunks that look at the stop flag); inputs published before a tick apply
to that tick. One further ahead than timing.max_catch_up makes the node
jump (state held, time moved, WARN), one gone back restarts from the
initial state, and a silent /clock is WARNed once (timing.clock_timeout).
"""

import time

from . import messages as M
from .node_loop import CATCH_UP_CHUNK, WAIT_SLICE
from .take import clock_ns

#: A lockstep node with no /clock yet says so again every this many timing.clock_timeout.
CLOCK_WAIT_REPEAT = 10


class LockstepMixin:
    """DrivetrainNode's external mode: follow /clock, never run ahead of it."""

    def _init_lockstep(self):
        self._clock_started = False
        self._clock_wall = None       # steady time of the latest /clock, s
        self._clock_silent = False
        # Steady time silence is counted from: the start, the latest /clock or resume.
        self._silence_from = time.monotonic()
        self._waiting_note = None     # steady time of the latest 'waiting for /clock' WARN
        self.clock_jumps = 0
        self.clock_silences = 0
        self._clock_now = None       # the latest /clock time in external mode, s

    def _external_loop(self):
        """Wait on /clock and the inputs; follow each /clock in turn (/clock wins)."""
        while not self.stop_event.is_set():
            self.taker.wait(WAIT_SLICE)
            self._take_external()
            if self._paused:
                self._serve_step()
            elif self._resumed:
                self._resumed = False
                rt = self.runtime
                if self._clock_started and self._clock_now > rt.sim.time + 0.5 * rt.step:
                    self._follow_clock(round(self._clock_now * 1e9))
            self._check_clock_silence()

    def _take_external(self):
        """Take inputs and /clock; inputs published before a tick apply to that tick."""
        inputs = sorted(self._taken(), key=lambda item: item[0])
        clocks = self.taker.take(self.sub_clock, M.CLOCK_IN_QOS.depth)
        first = 0
        for data, source_ns in clocks:
            last = first
            while last < len(inputs) and inputs[last][0] <= source_ns:
                last += 1
            if last > first:
                self._offer(inputs[first:last], self._clock_now or 0.0)
            first = last
            t_ns = clock_ns(data)
            self._record(self.sub_clock, data, t_ns)
            self._clock_heard()
            if self._paused:
                # Held, not integrated: a step or the resume goes up to it.
                self._clock_now = t_ns / 1e9
                if not self._clock_started:
                    with self.lock:
                        self._start_clock(self._clock_now)
                continue
            self._follow_clock(t_ns)
            if self.stop_event.is_set():
                return
        if first < len(inputs):
            self._offer(inputs[first:], self._clock_now or 0.0)

    def _clock_heard(self):
        wall = time.monotonic()
        if self._clock_silent:
            self._clock_silent = False
            self.get_logger().info(f'/clock is back after {wall - self._clock_wall:.3f} s')
        self._clock_wall = wall

    def _check_clock_silence(self):
        """
        WARN once when /clock stops (after timing.clock_timeout), or while none came yet.

        Paused time is not silence: it is counted from the resume on. Before a
        first /clock the node says what it waits for after clock_timeout and
        again every CLOCK_WAIT_REPEAT timeouts, since nothing else shows it is alive.
        """
        if self._clock_silent or self._paused:
            return
        timeout = self.runtime.values['timing.clock_timeout']
        now = time.monotonic()
        silent = now - max(self._silence_from, self._clock_wall or 0.0)
        if self._clock_wall is None:
            if silent > timeout and (self._waiting_note is None or
                                     now - self._waiting_note > CLOCK_WAIT_REPEAT * timeout):
                self._waiting_note = now
                self.get_logger().warning(
                    f'waiting for /clock: none came in {silent:.1f} s '
                    f'({self.count_publishers("/clock")} publishers of it seen); in '
                    'lockstep (use_sim_time or timing.mode external) the simulation '
                    'runs only as /clock moves: start the clock (a simulator, '
                    '`drivetrain-sim replay --clock`) or set timing.mode realtime')
            return
        if silent > timeout:
            self._clock_silent = True
            self.clock_silences += 1
            self.get_logger().warning(
                f'/clock silent for {silent:.3f} s (timing.clock_timeout {timeout:g} s): '
                'the simulation waits for it')

    def _follow_clock(self, t_ns):
        """
        Advance to /clock time t_ns: from scratch if it went back, by a jump if too far ahead.

        The catch-up runs CATCH_UP_CHUNK steps at a time, looking at the stop
        flag in between and letting the executor have the lock.
        """
        t = t_ns / 1e9
        rt = self.runtime
        jumped, cycle = False, None
        self.get_logger().debug(f'/clock {t:.6f} s (the model at {rt.sim.time:.6f} s)',
                                throttle_duration_sec=1.0)
        with self.lock:
            sim = rt.sim
            went_back = self._clock_started and t < sim.time - 0.5 * rt.step
            if not self._clock_started or went_back:
                if went_back:
                    self.get_logger().warning(
                        f'/clock went back from {sim.time:.6f} s to {t:.6f} s: '
                        'resetting the simulation to its initial state')
                if went_back:
                    rt.inputs.shift(t - sim.time)   # their age is simulated time run
                self._clock_now = t
                self._start_clock(t)
                cycle = rt.advance(0, t)
                steps = 0
            else:
                self._clock_now = t
                steps = rt.steps_until(t)
                limit = rt.values['timing.max_catch_up']
                if steps * rt.step > limit + 0.5 * rt.step:
                    self._jump(t, limit)
                    jumped = True
                    cycle, steps = rt.advance(0, t), 0
        while steps > 0:
            if self.stop_event.is_set():
                return
            chunk = min(steps, CATCH_UP_CHUNK)
            with self.lock:
                cycle = rt.advance(chunk, t)
            steps -= chunk
            if cycle.fault:
                break
        if steps == 0 and cycle is None:        # a /clock repeated: its output again
            with self.lock:
                cycle = rt.advance(0, t)
        self._after_cycle(cycle, t_ns)
        if jumped:
            self._publish_diagnostics()     # at once, and recorded: the file says it jumped

    def _start_clock(self, t):
        """Start from the initial state at /clock time t (the first /clock, or one gone back)."""
        self._clock_started = True
        self.runtime.reset()
        sim = self.runtime.sim
        sim.set_state(sim.y, phase=0.0, time=t)

    def _jump(self, t, limit):
        """Hold the state, move the time to t (with the lock held); WARN and count it."""
        sim = self.runtime.sim
        before = sim.time
        sim.set_state(sim.y, phase=sim.phase, time=t)
        # Not run, so not aged: an input that came before the jump is as fresh after it.
        self.runtime.inputs.shift(t - before)
        self.clock_jumps += 1
        self.get_logger().warning(
            f'/clock jumped {t - before:.6g} s ahead (from {before:.6f} s to {t:.6f} s), '
            f'beyond timing.max_catch_up {limit:g} s: the state is held and the time moved '
            f'(jump {self.clock_jumps})')
