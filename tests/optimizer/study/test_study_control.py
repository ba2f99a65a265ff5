"""Studies with control laws: a study-wide ``control`` and a varied one, each case simulated under
its law, agreeing with the API's own simulation of that case."""
import csv
import math

import pytest

HEAD = 'name = "ctl"\nkind = "grid"\n'
K2 = '[[vary]]\nname = "k2"\nvalues = [20000]\n'
SCENARIO = '[scenario]\nduration_s = 0.5\nlead_in_s = 0.2\n'


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_a_varied_control_law_runs_each_case_under_its_own_law(tmp_path):
    import qcar

    vary = ('[[vary]]\nname = "control"\nvalues = ["passive", "skyhook", "lqr:force_max=100"]\n'
            '[[vary]]\nname = "k2"\nvalues = [20000, 26000]\n')
    (tmp_path / "s.toml").write_text(HEAD + SCENARIO + vary)
    study = qcar.run_study(tmp_path / "s.toml", out=tmp_path / "o")
    rows = _rows(tmp_path / "o" / "cases.csv")
    assert study.status == "complete" and len(rows) == 6
    for row in rows:
        law = row["control"]
        ref = qcar.simulate(parameters={"k2": float(row["k2"])}, control=law, duration_s=0.5, lead_in_s=0.2)
        assert float(row["seat_wrms"]) == pytest.approx(ref.metrics["seat"]["wrms"], rel=1e-9)
        if law == "passive":
            assert row["control_force_rms"] == "" and row["stationary_seat_wrms"] != ""
            continue
        c = ref.metrics["control"]
        assert float(row["control_force_rms"]) == pytest.approx(c["force_rms"], rel=1e-9)
        assert float(row["control_saturation_fraction"]) == pytest.approx(c["saturation_fraction"])
        assert row["stationary_seat_wrms"] == ""  # the passive car's Lyapunov values are not the law's
        if law.startswith("skyhook"):
            assert float(row["control_energy_supplied_J"]) == 0 and float(row["control_power_mean"]) < 0
        else:
            assert float(row["control_force_peak"]) <= 100 * (1 + 1e-9)
    assert math.isclose(float(rows[0]["k2"]), 20000)


def test_a_study_wide_control_law(tmp_path):
    import qcar

    (tmp_path / "s.toml").write_text(HEAD.replace("grid", "variation") + 'control = "hybrid"\n' + SCENARIO
                                     + '[[vary]]\nname = "b1"\nvalues = [600]\n')
    qcar.run_study(tmp_path / "s.toml", out=tmp_path / "o")
    rows = _rows(tmp_path / "o" / "cases.csv")
    assert len(rows) == 2 and all(float(r["control_force_rms"]) > 0 for r in rows)
    ref = qcar.simulate(parameters={"b1": 600.0}, control="hybrid", duration_s=0.5, lead_in_s=0.2)
    assert float(rows[1]["seat_wrms"]) == pytest.approx(ref.metrics["seat"]["wrms"], rel=1e-9)


@pytest.mark.parametrize("text,needle", [
    ('control = "active-bound"\n' + SCENARIO + K2, "not a law to simulate"),
    (SCENARIO + '[[vary]]\nname = "control"\nvalues = ["skyhok"]\n', "unknown control law 'skyhok'"),
    (SCENARIO + '[[vary]]\nname = "control"\nvalues = [3]\n', "must be a string"),
    ('control = "skyhook"\n' + SCENARIO + '[parameters]\nb2_rebound = 3000\n' + K2,
     "b2_rebound has no meaning with --control skyhook"),
])
def test_bad_control_in_a_study_is_refused_before_any_case(text, needle, tmp_path):
    from qcar.optimizer.study import load_study

    import qcar

    (tmp_path / "s.toml").write_text(HEAD + text)
    with pytest.raises(qcar.UsageError) as exc:
        load_study(tmp_path / "s.toml")
    assert needle in str(exc.value) and "\n" not in str(exc.value)
