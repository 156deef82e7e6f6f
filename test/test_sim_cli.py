"""The ``sim`` command: outputs, and argparse errors (exit 2) naming the option."""

import json
import math

import pytest

from omni_polar_control.sim.sim_cli import main


def test_list(capsys):
    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    assert "rose-1/3-jump" in out and "limacon-x10-payload" in out


def test_scenario_run_writes_outputs(tmp_path):
    out = tmp_path / "run"
    rc = main(["--scenario", "limacon-x10", "--controller", "robust", "--preset", "practical",
               "--duration", "3", "--settle", "1", "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "limacon-x10" and m["controller"] == "robust"
    assert m["diverged"] is False
    assert m["n_steps"] == 300
    assert m["rms_path_error_m"] < 0.05
    lines = (out / "timeseries.csv").read_text().splitlines()
    assert lines[0].startswith("t_s,z_r,z_phi,z_theta")
    assert len(lines) == 301
    for name in ("xy", "errors", "voltages", "speed_scale"):
        assert (out / f"{name}.png").stat().st_size > 1000
    assert not (out / "estimates.png").exists()  # the robust law estimates nothing


def test_curve_run_with_realism(tmp_path):
    out = tmp_path / "curve"
    rc = main(["--curve", "r = 0.2 + 0.1*cos(phi)", "--mode", "path", "--v-d", "0.05",
               "--controller", "adaptive", "--real-encoders", "--delay", "--dac-bits", "14",
               "--duration", "2", "--out", str(out), "--no-figures", "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["kind"] == "path_following"
    assert m["settle_time_s"] == pytest.approx(0.5)
    assert math.isfinite(m["rms_position_error_m"])
    assert not list(out.glob("*.png"))


def test_platform_law_run_writes_its_estimates(tmp_path):
    # make demo runs offline the law config/sim.yaml selects: the platform law too.
    out = tmp_path / "platform"
    rc = main(["--scenario", "ellipse-robot", "--controller", "platform", "--plant",
               "rigid_body", "--real-encoders", "--duration", "2", "--settle", "1",
               "--out", str(out), "--quiet"])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "platform" and m["diverged"] is False
    header = (out / "timeseries.csv").read_text().splitlines()[0]
    assert "mass_hat" in header, header
    assert (out / "estimates.png").stat().st_size > 1000
    # Every law the core offers is a --controller choice.
    from omni_polar_control.core.types import ControllerKind
    from omni_polar_control.sim.sim_cli import CONTROLLERS

    assert set(CONTROLLERS) == {k.value for k in ControllerKind}


@pytest.mark.parametrize(("flags", "expected"), [([], 0), (["--delay-s", "0.002"], 0),
                                                 (["--delay"], 1), (["--delay-s", "0.025"], 2)])
def test_platform_law_predicts_over_the_whole_periods_the_run_delays(monkeypatch, tmp_path,
                                                                     flags, expected):
    # At 100 Hz: no delay or 2 ms is within the period (0); --delay is one period; 25 ms is
    # two whole periods and a half (2), as the node's law follows its sync mode's delay.
    import omni_polar_control.sim.simulate as simulate_module
    from omni_polar_control.core.platform.law import platform_config

    seen = []
    real = simulate_module.simulate

    def spy(sc, kind, config, opts, **kw):
        seen.append(platform_config(config).delay_periods)
        return real(sc, kind, config, opts, **kw)

    monkeypatch.setattr(simulate_module, "simulate", spy)
    rc = main(["--scenario", "ellipse-robot", "--controller", "platform", "--duration", "0.2",
               "--settle", "0.1", "--out", str(tmp_path / "run"), "--no-figures", "--quiet",
               *flags])
    assert rc == 0 and seen == [expected]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--curve", "__import__('os')"], "--curve"),
        (["--curve", "0.2 + x"], "unknown name 'x'"),
        (["--scenario", "rose-5"], "--scenario"),
        (["--scenario", "payload", "--rate", "-1"], "--rate"),
        (["--scenario", "payload", "--duration", "abc"], "--duration"),
        (["--scenario", "payload", "--controller", "pid"], "--controller"),
        (["--scenario", "payload", "--v-d", "0.1"], "--v-d"),
        (["--curve", "0.3", "--v-d", "0.1"], "--v-d"),
        (["--curve", "0.3", "--slip", "1.5"], "--slip"),
        (["--scenario", "payload", "--dac-bits", "0"], "--dac-bits"),
        ([], "--scenario"),
        (["--scenario", "payload", "--plant", "ode"], "--plant"),
        (["--scenario", "payload", "--plant", "rigid_body", "--slip", "0.1"], "slip_fraction"),
    ],
)
def test_bad_input_exits_2_naming_the_option(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_start_ramp_option_starts_the_reference_from_rest(tmp_path):
    import csv

    out = tmp_path / "ramp"
    rc = main(["--scenario", "payload", "--duration", "1", "--start-ramp", "2", "--out",
               str(out), "--no-figures", "--quiet"])
    assert rc == 0
    rows = list(csv.DictReader((out / "timeseries.csv").open()))
    # payload tracks phi_d' = 0.05 rad/s; ramped, phi_d' rises from 0 (w(0) = 0) and
    # reaches w(0.5) = 0.5 of it at t = 1 s (half the 2 s ramp).
    rate_col = next(k for k in rows[0] if k.startswith("z_d_dot") and "phi" in k)
    assert float(rows[0][rate_col]) == 0.0
    assert 0.0 < float(rows[-1][rate_col]) < 0.05 * 0.5 + 1e-9
    with pytest.raises(SystemExit):
        main(["--scenario", "payload", "--start-ramp", "-1", "--quiet"])


def test_plant_option_selects_the_plant(tmp_path, capsys):
    # Coulomb friction on the Eq. 11 plant: f = 0.3 holds a wheel at rest for |0.4 U| <= 0.3,
    # so the same short run differs from the constant-f one.
    import json

    runs = {}
    for extra in ([], ["--coulomb-friction"]):
        out = tmp_path / ("coulomb" if extra else "constant")
        assert main(["--scenario", "limacon-x10", "--controller", "robust", "--duration", "1",
                     "--plant", "eq11", "--out", str(out), "--no-figures", *extra]) == 0
        assert "eq11 plant" in capsys.readouterr().out
        runs[bool(extra)] = json.loads((out / "metrics.json").read_text())
    assert runs[True]["rms_voltage_v"] != runs[False]["rms_voltage_v"]

