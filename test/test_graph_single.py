"""bringup --single-process on the sim backend: it drives, and it stops at 0 V.

Judged from the hardware node's write log (``write_log_path``): every DAC
write, one line each (unix time, three DAC codes, three model volts). The
robot was driven if some write is non-zero; the motors were left safe if the
last write is exactly 0 V on every wheel. Graphs run one after another.
"""

import os
import signal
import subprocess

import pytest

from rosproc import executable, ros_env, start, stop, wait_for

pytestmark = pytest.mark.graph


def volts(path):
    """Return the volts ``[[u1, u2, u3], ...]`` of every write in the log."""
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        fields = line.split()
        if len(fields) == 7:  # a line still being written has fewer fields
            rows.append([float(v) for v in fields[4:7]])
    return rows


def assert_drove_then_zero(writes):
    driven = [w for w in writes if max(abs(v) for v in w) > 0.05]
    # The sim ellipse needs volts on every wheel: many writes are non-zero…
    assert len(driven) > 100, f"{len(driven)} non-zero writes of {len(writes)}"
    # …and the very last one is 0 V on all three channels.
    assert writes[-1] == [0.0, 0.0, 0.0], writes[-3:]


def test_single_process_duration_run_drives_and_ends_at_zero(tmp_path):
    log = tmp_path / "writes.log"
    out = subprocess.run([str(executable("bringup")), "--sim", "--single-process",
                          "--duration", "8", "--status-period", "0",
                          "-p", f"hardware_node:write_log_path:={log}"],
                         env=ros_env(85), capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "running (single process)" in out.stdout
    writes = volts(log)
    # 8 s at 100 Hz ≈ 800 writes (plus the 0 V writes of configure and stop).
    assert len(writes) > 600, len(writes)
    assert_drove_then_zero(writes)


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_single_process_sigint_mid_run_exits_zero_at_zero_volts(tmp_path, inherited):
    log = tmp_path / "writes.log"
    cmd = [str(executable("bringup")), "--sim", "--single-process", "--status-period", "0",
           "-p", f"hardware_node:write_log_path:={log}"]
    if inherited == "default":
        proc = start(cmd, 86, log_path=tmp_path / "bringup.log")
    else:
        # Started from a script with "&": SIGINT arrives ignored; bringup must
        # still stop on it (Python raises no KeyboardInterrupt then).
        with open(tmp_path / "bringup.log", "wb") as out:
            proc = subprocess.Popen(cmd, env=ros_env(84), stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True, preexec_fn=_ignore_sigint)
    try:
        def driving():
            writes = volts(log)
            nonzero = [max(abs(v) for v in w) > 0.05 for w in writes]
            return sum(nonzero) > 150 and all(nonzero[-20:])

        assert wait_for(driving, 40.0, interval=0.1), (tmp_path / "bringup.log").read_text()
        # Mid-run: the last writes were all non-zero, so "last is 0 V" can fail.
        os.kill(proc.pid, signal.SIGINT)
        assert proc.wait(30) == 0, (tmp_path / "bringup.log").read_text()
        assert_drove_then_zero(volts(log))
    finally:
        stop(proc)


def test_single_process_records_the_graphs_topics_and_bag_report_reads_them(tmp_path):
    # The same recorder and topics as the multi-process graph (cli/recorder.py's TOPICS).
    from figure_check import axes_without_data

    from omni_polar_control.cli.recorder import TOPICS
    from omni_polar_control.cli.report import main as bag_report
    from omni_polar_control.cli.report import read_bag, run_from_bag, sample_clock
    from omni_polar_control.sim.run_files import figures, latency_histogram_figure

    bag = tmp_path / "bag"
    out = subprocess.run([str(executable("bringup")), "--sim", "--single-process", "--record",
                          str(bag), "--duration", "5", "--status-period", "0"],
                         env=ros_env(157), capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (bag / "metadata.yaml").is_file(), out.stdout + out.stderr
    data = read_bag(bag)
    counts = {t: len(v) for t, v in data.items()}
    # 5 s at 100 Hz after the recorder subscribed: about 500 of each sample topic.
    for topic in ("wheel_states", "wheel_voltage_cmd", "polar_pose", "odom", "reference",
                  "controller_state", "sim/true_pose"):
        assert counts[topic] > 400, counts
    assert counts["/diagnostics"] > 0, counts
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        recorded = {c.topic for c in reader.connections}
    assert {t if t.startswith("/") else f"/{t}" for t in TOPICS} <= recorded, recorded
    assert bag_report([str(bag), "--out", str(tmp_path / "report"), "--settle-time", "1"]) == 0
    assert (tmp_path / "report" / "estimates.png").stat().st_size > 10_000
    # Every figure bag_report draws (the demo's graph figures) shows data.
    import matplotlib.pyplot as plt

    run = run_from_bag(bag, settle_time_s=1.0, data=data)
    drawn = dict(figures(run))
    drawn["latency"] = latency_histogram_figure(sample_clock(data)["latency_s"])
    try:
        assert {"xy", "errors", "voltages", "estimates", "latency"} <= set(drawn)
        for name, fig in drawn.items():
            assert not axes_without_data(fig), (name, axes_without_data(fig))
        # The platform law of config/sim.yaml: its own estimates, in their units.
        assert drawn["estimates"].axes[0].get_ylabel() == "mass [kg]"
    finally:
        for fig in drawn.values():
            plt.close(fig)
