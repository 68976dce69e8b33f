"""The example campaign covers the whole catalog at three phases of the full procedure."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from harness.campaign.plan import load
from harness.faults import all_faults
from harness.faults.spec import parse_spec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "campaigns" / "all-faults.toml"
# Where the triggers act: a step of pin finding, of the calibration check, and the cut.
PARTS = ("pin", "calibration_check", "mill")


def test_all_faults_example_injects_every_catalog_fault_at_three_phases_of_full():
    camp = load(EXAMPLE)
    assert {r.spec.scenario for r in camp.runs} == {"full"}
    golden = [r for r in camp.runs if r.golden_id is None]
    assert len(golden) == 1 and not golden[0].spec.faults
    faulted = [r for r in camp.runs if r.golden_id is not None]
    assert {r.fault_type for r in faulted} == set(all_faults())
    phases = Counter()
    for r in faulted:
        (spec,) = r.spec.faults
        trig = parse_spec(spec).trigger
        assert trig.phase is not None, spec
        phases[trig.phase] += 1
    assert len(phases) == 3
    assert all(any(p.startswith(part) for p in phases) for part in PARTS), phases
    per_type = Counter(r.fault_type for r in faulted)
    assert all(n % 3 == 0 for n in per_type.values()), per_type
    # The shortened cut of [set], the only overrides (the physics is unchanged).
    keys = {k for r in camp.runs for k, _ in r.spec.overrides}
    assert keys == {"mill.cavity_size_m", "mill.finish_allowance_m"}
