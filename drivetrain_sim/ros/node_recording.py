"""
The node's recording (MCAP, recorder.Recorder) and live rerun view (viz.live.LiveLogger).

Both run on their own threads and neither can stop the loop when it fails.
"""

import os

from . import messages as M
from . import node_chain
from . import node_driver
from ..files import output_encoding as E
from ..core.model import ParameterError
from .recorder import default_path, Recorder


class RecordingMixin:
    """DrivetrainNode's recorder and viewer: opened at start, written each cycle."""

    def _start_recorder(self, values):
        """Record every input and output, and the parameters (recording.py)."""
        run = dict(values, **{'use_sim_time': self.mode == 'external',
                              'run.mode': self.mode, 'run.epoch_ns': self._epoch_ns,
                              'run.node': self.get_fully_qualified_name()})
        # Where the node owns time (fast) or follows a clock, the recorder may hold the
        # loop back rather than drop; in real time it never blocks, and counts drops.
        recorder = Recorder(values['recording.path'] or None, parameters=run,
                            node_name=self.get_fully_qualified_name(),
                            blocking=self.mode != 'realtime')
        for endpoint, type_name, qos in (
                (self.pub_joints, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_shaft, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_absorber, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_absorber_state, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_speed, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_springs, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_clutch, 'sensor_msgs/msg/JointState', M.OUTPUT_QOS),
                (self.pub_slip_energy, 'std_msgs/msg/Float64', M.OUTPUT_QOS),
                (self.pub_state, E.STATE_TOPIC[1], M.OUTPUT_QOS),
                (self.sub_torque, 'std_msgs/msg/Float64', M.INPUT_QOS),
                (self.sub_throttle, 'std_msgs/msg/Float64', M.INPUT_QOS),
                (self.pub_clock, 'rosgraph_msgs/msg/Clock', M.CLOCK_OUT_QOS),
                (self.sub_clock, 'rosgraph_msgs/msg/Clock', M.CLOCK_IN_QOS),
                (self.pub_diag, 'diagnostic_msgs/msg/DiagnosticArray', M.DIAGNOSTICS_QOS),
                *node_driver.recorded(self)):
            if endpoint is not None and endpoint not in self._silent:
                recorder.add_topic(endpoint.topic_name, type_name, qos)
        status = recorder.status()
        if status['error']:
            self.get_logger().error(f'recording to {status["path"]} failed: '
                                    f'{status["error"]}; the simulation goes on without it')
        else:
            self.get_logger().info(f'recording to {status["path"]}')
        return recorder

    def _start_viewer(self, values):
        """Stream to rerun (visualization.LiveLogger: batched on its own thread)."""
        path = values['rerun.path'] or None
        if path is None and values['rerun.mode'] == 'save':
            base = self.recorder.status()['path'] if self.recorder is not None else None
            path = os.path.splitext(base)[0] + '.rrd' if base else \
                os.path.splitext(default_path())[0] + '.rrd'
        try:
            viewer = node_chain.viewer(self.chain, values['rerun.mode'],
                                       url=values['rerun.url'] or None, path=path)
        except ValueError as error:
            raise ParameterError(f'rerun: {error}') from None
        status = viewer.status()
        self.get_logger().info(f'rerun: {status["mode"]} {status["url"] or status["path"]}'
                               + (f' ({status["warning"]})' if status['warning'] else ''))
        return viewer

    def _record(self, endpoint, msg, stamp_ns):
        if self.recorder is not None and self._recording_open:
            self.recorder.write(endpoint.topic_name, msg, stamp_ns)
