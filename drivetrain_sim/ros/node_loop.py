"""
The node's loop thread: the realtime and fast loops, steps on request, the cycle's end.

- realtime: the thread sleeps to absolute deadlines on the steady clock
  (timing.Pacer), then runs one cycle; the stamps are the ROS time at the
  first cycle + t (`_anchor`);
- fast: the same thread without sleeping, timing.fast_batch periods a call;
- external: node_lockstep.LockstepMixin.

While paused the loop takes the inputs every period and serves a step
request (`run_steps` hands the count over from the executor thread).
"""

import math
import sys
import threading
import time

import numpy as np

from . import realtime_settings
from ..core.inputs import STALE
from ..core.timing import Pacer

#: Physics steps integrated between two looks at the stop flag in a catch-up:
#: 0.1 s of simulated time at the default step, a few ms of wall time.
CATCH_UP_CHUNK = 200
#: Publish periods a step request runs between two looks at the stop flag.
STEP_CHUNK = 1000
#: Longest the lockstep loop blocks without looking at the stop flag and /clock's age, s.
WAIT_SLICE = 0.1
#: Python's thread switch interval in fast mode when realtime.switch_interval is 0, s.
#: At the default 5 ms the flat-out loop starved the executor thread: a get_state call
#: took 35-190 ms at p50 and up to 5 s; at 0.1 ms it is answered in about 1 ms, at no
#: cost in speed (docs/test_rig.md).
FAST_SWITCH_INTERVAL = 1e-4


class LoopMixin:
    """DrivetrainNode's loop thread: started, stopped, paced, stepped."""

    def _init_loop(self):
        self._resumed = False
        self._wake = threading.Event()
        self._control = threading.Condition()
        self._step_request = 0
        self._step_result = None
        self.realtime_results = []
        # Realtime stamps are epoch + simulated time; the epoch is set again at the
        # first cycle (_anchor), so that the first output carries the wall clock.
        self._epoch_ns = self.get_clock().now().nanoseconds if self.mode == 'realtime' else 0
        self._anchored = self.mode != 'realtime'
        self._fault_time = None
        self.pacer = None
        self._thread = None
        self.failed = None          # the exception that ended the loop, if one did

    def start(self):
        """Start the loop thread (every mode: it takes the inputs)."""
        self._thread = threading.Thread(target=self._loop, name='drivetrain_loop', daemon=True)
        self._thread.start()

    def stop(self):
        """Stop the loop thread and wait for it, then finish the recording."""
        self.stop_event.set()
        self._wake.set()
        self.taker.wake()
        with self._control:
            self._control.notify_all()
        if self._thread is not None:
            self._thread.join()
        with self.lock:
            # What arrives from now on comes after the run: it is not recorded (nor dropped).
            self._recording_open = False
        if self.viewer is not None:
            self.viewer.close()
        if self.recorder is not None:
            status = self.recorder.close()
            self.get_logger().info(
                f'recording {status["state"]}: {status["path"]}, {status["written"]} '
                f'messages, {status["dropped"]} dropped')
        self.taker.destroy()

    def finished(self):
        """Return True once the loop ended on its own (timing.duration, a fault)."""
        return False        # the plain node's loop sets stop_event then, which main waits on

    def _loop(self):
        switch_interval = sys.getswitchinterval()
        try:
            self._apply_realtime_settings()
            if self._paused:
                self.get_logger().info('started paused: drivetrain/resume or drivetrain/step')
            {'realtime': self._realtime_loop, 'fast': self._fast_loop,
             'external': self._external_loop}[self.mode]()
        except Exception as error:          # the loop must never die silently
            self.get_logger().fatal(f'simulation loop failed: {error!r}')
            self.failed = error
            self.stop_event.set()
            raise
        finally:
            sys.setswitchinterval(switch_interval)     # process-wide: an in-process node's host

    def _apply_realtime_settings(self):
        """realtime.* parameters, on this (the loop) thread; one WARN for each refused."""
        v = self.runtime.values
        switch_interval = v['realtime.switch_interval']
        implied = not switch_interval and self.mode == 'fast'
        # A SCHED_FIFO thread that never sleeps (fast, or a lockstep catch-up) would
        # starve the machine: the priority is for the paced realtime loop only.
        priority = v['realtime.priority'] if self.mode == 'realtime' else 0
        self.realtime_results = realtime_settings.apply(
            priority, self._cpus, v['realtime.lock_memory'],
            FAST_SWITCH_INTERVAL if implied else switch_interval)
        if implied:
            name, applied, text = self.realtime_results.pop()
            self.realtime_results.append((name, applied, text + " (fast mode's default: the "
                                          'services answer while the loop runs flat out)'))
        for name, applied, text in self.realtime_results:
            if applied:
                self.get_logger().info(f'{name}: {text}')
            else:
                self.get_logger().warning(f'{name}: {text}')

    def _realtime_loop(self):
        self.pacer = Pacer(self.runtime.period)
        while not self.stop_event.is_set():
            if self._paused:
                self._paused_wait()
                continue
            if self._resumed:
                # Paused time is not owed: the schedule restarts from now (no burst).
                self._resumed = False
                self.pacer.reanchor()
            if not self._anchored:
                self.pacer.reanchor()
                self._anchor()
            self.pacer.wait()
            now = time.monotonic()
            self._take_inputs(now)
            self._run_cycle(now)

    def _fast_loop(self):
        while not self.stop_event.is_set():
            if self._paused:
                self._paused_wait()
                continue
            self._resumed = False
            now = time.monotonic()
            self._take_inputs(now)
            self._run_batch(now)

    def _paused_wait(self):
        """Realtime and fast while paused: take the inputs every period, serve a step."""
        self._wake.wait(self.runtime.period)
        self._wake.clear()
        self._take_inputs(time.monotonic())
        self._serve_step()

    def _anchor(self):
        """
        Realtime: set the epoch so that the simulated time now is the ROS time now.

        Called as the pacer's schedule starts, before the first cycle (or the
        first drivetrain/step of a node started paused): each output is then
        stamped with the ROS time of its cycle's deadline, from the first on
        (the duplicate-name wait and the start of the threads are not in the
        stamps), and the recording is told the epoch. Time paused later is not
        simulated and not stamped: after a resume the stamps go on from where
        they stood.
        """
        self._anchored = True
        rt = self.runtime
        self._epoch_ns = self.get_clock().now().nanoseconds - round(rt.sim.time * 1e9)
        if self.recorder is not None:
            self.recorder.parameter_change({'run.epoch_ns': self._epoch_ns},
                                           self._epoch_ns + round(rt.sim.time * 1e9))

    def _serve_step(self):
        """Run a pending drivetrain/step request (loop thread) and hand its result back."""
        with self._control:
            requested = self._step_request
        if not requested:
            return
        done = self._run_steps(requested)
        with self._control:
            self._step_request = 0
            self._step_result = done
            self._control.notify_all()

    def _run_steps(self, count):
        """Run up to `count` publish periods back to back and publish them; return how many."""
        rt = self.runtime
        if self.mode == 'external':
            # /clock wins: the node never runs ahead of the latest /clock.
            if not self._clock_started:
                return 0
            count = min(count, max(0, math.floor(
                (self._clock_now - rt.sim.time) / rt.period + 1e-6)))
        if not self._anchored:
            self._anchor()          # realtime started paused: its first outputs are these
        epoch = self._epoch_ns
        done = 0
        while done < count and not self.stop_event.is_set():
            chunk = min(count - done, STEP_CHUNK)
            now = self._input_time() or 0.0
            with self.lock:
                out, cycle = rt.cycles(chunk, now)
            self._report(cycle)
            if len(out.time):
                self._publish_rows(out, epoch + np.round(out.time * 1e9).astype(np.int64))
            done += chunk
        return done

    def _run_cycle(self, now):
        with self.lock:
            cycle = self.runtime.cycle(now)
            sim_time = self.runtime.sim.time
        stamp_ns = self._epoch_ns + round(sim_time * 1e9)
        self._after_cycle(cycle, stamp_ns)
        self._stop_at_duration(sim_time)

    def _stop_at_duration(self, sim_time):
        """Stop the node once timing.duration (if set) is reached."""
        if self.duration and sim_time >= self.duration - 0.5 * self.runtime.step:
            self.get_logger().info(f'timing.duration {self.duration:g} s reached: stopping')
            self.stop_event.set()

    def _run_batch(self, now):
        """
        Fast mode: timing.fast_batch periods in one kernel call, then their outputs.

        The inputs are taken once a batch (at `now`): a batch of 20 periods
        is 20 ms of simulated time, under a millisecond of wall time here.
        """
        runtime = self.runtime
        count = runtime.fast_batch
        if self.duration:
            left = round((self.duration - runtime.sim.time) / runtime.period)
            count = max(1, min(count, left))
        with self.lock:
            out, cycle = runtime.cycles(count, now)
            sim_time = runtime.sim.time
        self._report(cycle)
        if len(out.time):
            stamps = self._epoch_ns + np.round(out.time * 1e9).astype(np.int64)
            self._publish_rows(out, stamps)
        self._stop_at_duration(sim_time)

    def _after_cycle(self, cycle, stamp_ns):
        if self._report(cycle):
            self._publish(cycle.outputs, stamp_ns)

    def _report(self, cycle):
        """Log what a cycle changed (stale inputs, a reset); True if it has outputs."""
        self._source = cycle.source
        if cycle.stale_changed:
            if cycle.source == STALE:
                self.get_logger().warning(
                    'engine inputs are stale (older than input_timeout '
                    f'{self.runtime.values["input_timeout"]:g} s): zero mean torque, '
                    'zero throttle until they return')
            else:
                self.get_logger().info(f'engine inputs are back: {cycle.source}')
        if cycle.fault:
            self._fault_time = time.monotonic()
            self.get_logger().error('the state became non-finite: reset to the initial '
                                    'state; the simulation goes on')
            return False
        return True

    def run_steps(self, count):
        """
        Have the loop thread run `count` publish periods; return how many ran, None if stopping.

        The executor thread waits here (drivetrain/step, StepSimulation and
        SimulateSteps all do): the loop runs the steps and publishes their
        outputs before it hands the count back.
        """
        with self._control:
            self._step_result = None
            self._step_request = int(count)
            self._wake.set()
            self.taker.wake()
            while self._step_result is None and not self.stop_event.is_set():
                self._control.wait(WAIT_SLICE)
            return self._step_result
