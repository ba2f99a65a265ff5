"""The control spec (models.control): defaults, the canonical text, and every bad spec refused
with one line (exit status 2 at the command line, before any work)."""
import pytest
from qcar.models import control
from qcar.models.errors import UsageError


def test_defaults_are_the_documented_ones():
    sky = control.parse("skyhook")
    assert sky.parameters == {"c_sky": 2500.0, "c_min": 300.0, "c_max": 4000.0}
    assert sky.semi_active and not sky.active and not sky.bound and not sky.passive
    assert control.parse("active-bound").parameters == {"force_max": 1000.0}
    assert control.parse("semi-active-bound").parameters == {"c_min": 300.0, "c_max": 4000.0}
    lqr = control.parse("lqr:w_force=2e-6, force_max=800")
    assert lqr.active and lqr.get("force_max") == 800.0 and lqr.get("w_force") == 2e-6
    assert "force_max" not in control.parse("lqr").parameters  # unsaturated unless given
    assert control.parse(" passive ") == control.PASSIVE and control.PASSIVE.passive
    # a skyhook car gives the vehicle all four gains, c_ground = 0
    assert control.parse("skyhook:c_sky=10").vehicle_parameters() == {
        "c_sky": 10.0, "c_ground": 0.0, "c_min": 300.0, "c_max": 4000.0}


@pytest.mark.parametrize("text", ["skyhook:c_sky=2500.5,c_min=0,c_max=4000", "lqr:w_susp=1e-3,force_max=750",
                                  "hybrid", "passive", "active-bound:force_max=2000,rate_max=1e5"])
def test_the_canonical_text_parses_to_the_same_spec(text):
    spec = control.parse(text)
    assert control.parse(str(spec)) == spec
    assert control.parse(spec) == spec


@pytest.mark.parametrize("text,needle", [
    ("skyhok", "unknown control law 'skyhok' (did you mean 'skyhook'?)"),
    ("lqr:c_sky=1", "unknown parameter 'c_sky'"),
    ("skyhook:c_sky=1,c_sky=2", "c_sky is given twice"),
    ("skyhook:c_min=5000", "c_min must be <= c_max"),
    ("lqr:force_max=-1", "force_max must be > 0 N"),
    ("active-bound:force_max=0", "force_max must be > 0 N"),
    ("groundhook:c_ground=-5", "c_ground must be >= 0"),
    ("lqr:w_force=0", "w_force must be > 0"),
    ("skyhook:c_sky=abc", "c_sky must be a number"),
    ("skyhook:c_sky=nan", "c_sky must be finite"),
    ("skyhook:c_sky", "expected NAME=VALUE"),
    ("skyhook:", "nothing after ':'"),
    (3, "control must be a spec string"),
])
def test_bad_specs_are_one_line_usage_errors(text, needle):
    with pytest.raises(UsageError) as exc:
        control.parse(text)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
