"""
The sweep's table on disk is in spec order (design, then drive), computed or resumed.

In process, serial engine, two short drives listed against their names' order
and designs listed against their values' order, so neither a sort by drive
path nor by value gives the spec order by accident. The file is read back in
its stored row order by pyarrow's reader (no ORDER BY); no DDS.
"""

import pyarrow.parquet as pq

from drivetrain_sim.sweep import plan as sweep_plan
from drivetrain_sim.sweep.spec import parse

DRIVE = """duration: 0.2
points:
  - {time: 0.0, throttle: 0.3}
  - {time: 0.2, throttle: 0.6}
"""


def spec_in(folder):
    """Three designs (values descending) over two drives (names descending)."""
    for name in ('zz.yaml', 'aa.yaml'):
        (folder / name).write_text(DRIVE)
    return parse({'axes': {'absorber.stiffness': [250.0, 150.0, 200.0]},
                  'drives': ['zz.yaml', 'aa.yaml'], 'metrics': ['shaft_torque_max']},
                 base_dir=str(folder))


def stored_order(path):
    """(design, drive file name, stiffness) of each row in the order the file holds them."""
    table = pq.read_table(path).to_pylist()
    return [(r['design'], r['drive'].rsplit('/', 1)[-1], r['absorber.stiffness'])
            for r in table]


def test_the_table_holds_its_rows_in_spec_order_computed_and_resumed(tmp_path):
    """Design-major, drives as listed; the same after a rerun that computes nothing."""
    spec = spec_in(tmp_path)
    out = str(tmp_path / 'table.parquet')
    expected = [(d, drive, value) for d, value in enumerate((250.0, 150.0, 200.0))
                for drive in ('zz.yaml', 'aa.yaml')]
    first = sweep_plan.execute(spec, out, sweep_plan.plan(spec, out), engine='serial')
    assert first.computed == 6 and first.errors == 0
    assert stored_order(out) == expected
    again = sweep_plan.execute(spec, out, sweep_plan.plan(spec, out), engine='serial')
    assert again.computed == 0 and again.resumed == 6
    assert stored_order(out) == expected
