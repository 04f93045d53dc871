"""
The file formats: YAML configs and --set, scenarios, MCAP and CDR, recovery, FMUs.

Reads and writes files; never rclpy or rerun. Imports core only.
"""

__all__ = [
    'cdr',
    'cdr_encode',
    'chain_recording',
    'config',
    'description',
    'fmu',
    'msg_definitions',
    'output_encoding',
    'recording',
    'recover',
    'run_info',
    'run_table',
    'scenario',
    'yamlfile',
]
