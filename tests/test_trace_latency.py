"""trace --stats: latency after SYNC per identifier, and output into a closed pipe."""

import subprocess
import sys

import can

from harness.trace import compute_stats


def _msg(t: float, can_id: int) -> can.Message:
    return can.Message(timestamp=t, arbitration_id=can_id, is_extended_id=False, data=b"\x01")


def test_latency_after_sync_per_id():
    msgs = []
    for k in range(3):
        t0 = 10.0 + k * 0.0182
        msgs += [_msg(t0, 0x080), _msg(t0 + 0.000118, 0x181), _msg(t0 + 0.0015 + k * 1e-5, 0x201)]
    st = compute_stats(msgs)
    pos = st.ids[(False, 0x181)]
    assert len(pos.after_sync_ns) == 3
    assert abs(pos.sync_latency_mean_s - 0.000118) < 1e-9
    sp = st.ids[(False, 0x201)]
    assert abs(sp.sync_latency_max_s - 0.00152) < 1e-9
    assert abs(sp.sync_latency_mean_s - 0.00151) < 1e-9
    assert st.ids[(False, 0x080)].sync_latency_mean_s is None


def test_frames_before_the_first_sync_have_no_latency():
    st = compute_stats([_msg(1.0, 0x701), _msg(1.1, 0x080), _msg(1.2, 0x701)])
    assert st.ids[(False, 0x701)].after_sync_ns == [100_000_000]


def test_stats_into_a_closed_pipe_is_not_an_error(tmp_path):
    log = tmp_path / "t.log"
    with can.Logger(str(log)) as w:
        for k in range(20000):
            w(_msg(1.0 + k * 1e-3, 0x080 if k % 18 == 0 else 0x181))
    cmd = f"{sys.executable} -m harness trace {log} | head -1"
    proc = subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr
    assert proc.stdout.startswith("(")
