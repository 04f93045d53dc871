"""
The sweep's table on disk is in spec order (design, then drive), computed or resumed.

In process, serial engine, two short drives listed against their names' order
and designs listed against their values' order, so neither a sort by drive
path nor by value gives the spec order by accident. The file is read back in
its stored row order by pyarrow's reader (no ORDER BY); no DDS.
"""

import time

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


def test_the_flush_period_is_the_environment_s_when_it_is_a_positive_number(monkeypatch):
    """DRIVETRAIN_SIM_SWEEP_FLUSH: 0.2 and 0.5 taken; 0, −1, text and unset give 1 s."""
    from drivetrain_sim.sweep import table
    for text, expected in (('0.2', 0.2), ('0.5', 0.5), ('3', 3.0), ('0', 1.0), ('-1', 1.0),
                           ('soon', 1.0), ('', 1.0)):
        monkeypatch.setenv('DRIVETRAIN_SIM_SWEEP_FLUSH', text)
        assert table.flush_seconds() == expected, text
    monkeypatch.delenv('DRIVETRAIN_SIM_SWEEP_FLUSH')
    assert table.flush_seconds() == table.FLUSH_SECONDS == 1.0


def test_rows_are_written_to_a_part_once_the_period_is_over_or_512_wait(tmp_path, monkeypatch):
    """A part file per flush: after the period (waited on, not slept), or at 512 rows at once."""
    import pyarrow as pa
    from drivetrain_sim.sweep import table
    monkeypatch.setenv('DRIVETRAIN_SIM_SWEEP_FLUSH', '3600')      # no flush by the clock
    wanted = pa.schema([('key', pa.string()), ('x', pa.float64())])
    writer = table.PartWriter(str(tmp_path / 'out.parquet'), wanted)
    for k in range(511):
        writer.add({'key': str(k), 'x': float(k)})
    assert writer.written == 0 and writer.pending
    writer.add({'key': '511', 'x': 511.0})
    assert writer.written == 512 and not writer.pending
    monkeypatch.setenv('DRIVETRAIN_SIM_SWEEP_FLUSH', '0.01')
    timed = table.PartWriter(str(tmp_path / 'timed.parquet'), wanted)
    timed.add({'key': 'a', 'x': 1.0})
    start = timed._last
    while time.monotonic() - start < 0.02:      # the period is over, by the writer's clock
        time.sleep(0.005)
    timed.add({'key': 'b', 'x': 2.0})
    assert timed.written == 2
    parts = sorted((tmp_path / 'timed.parquet.parts').glob('part-*.parquet'))
    assert len(parts) == 1 and pq.read_table(parts[0]).column('key').to_pylist() == ['a', 'b']


def test_rows_of_a_table_with_more_columns_are_still_found(tmp_path):
    """A table holding every wanted column and more (an older metric set) resumes its rows."""
    import pyarrow as pa
    from drivetrain_sim.sweep import table
    path = tmp_path / 'wide.parquet'
    pq.write_table(pa.table({'key': ['k1', 'k2'], 'x': [1.0, 2.0], 'extra': ['a', 'b']}), path)
    wanted = pa.schema([('key', pa.string()), ('x', pa.float64())])
    found = table.existing_rows(str(path), wanted, {'k2'})
    assert found == {'k2': {'key': 'k2', 'x': 2.0}}
