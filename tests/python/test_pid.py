"""PID and wheel mixer from Python: hand-computed responses, windup, clamping, typed errors."""

import math

import pytest

from agv.control import Pid, PidParameters, PidStatus, mix_wheels

DT = 1.0 / 30.0


def wide() -> Pid:
    return Pid(PidParameters(output_min=-10.0, output_max=10.0, integral_limit=100.0))


def test_defaults_are_the_papers_tuning() -> None:
    p = PidParameters()
    assert (p.kp, p.ki, p.kd) == (1.0, 0.0, 1.0)
    assert p.nominal_dt_s == pytest.approx(1.0 / 30.0)
    assert Pid().parameters.kd == 1.0


def test_step_response() -> None:
    pid = wide()
    # u = e + (e - e_prev) at the nominal period; no derivative on the first sample.
    assert [pid.update(e, DT) for e in (0.0, 0.5, 0.5, 0.5)] == pytest.approx([0.0, 1.0, 0.5, 0.5])


def test_ramp_response() -> None:
    pid = wide()
    outputs = [pid.update(0.1 * k, DT) for k in range(6)]
    assert outputs == pytest.approx([0.0] + [0.1 * k + 0.1 for k in range(1, 6)])


def test_derivative_is_time_step_aware() -> None:
    pid = wide()
    pid.update(0.0, DT)
    assert pid.update(0.5, DT / 2) == pytest.approx(0.5 + 1.0)


def test_integral_and_windup_bound() -> None:
    pid = Pid(PidParameters(kp=0.0, kd=0.0, ki=1.0, integral_limit=0.3))
    outputs = [pid.update(1.0, DT) for _ in range(100)]
    assert outputs[:3] == pytest.approx([0.3, 0.3, 0.3])
    assert max(outputs) == pytest.approx(0.3)
    assert pid.update(-1.0, DT) == pytest.approx(-0.3)


def test_output_clamped_and_terms_reported() -> None:
    pid = Pid()
    out, status = pid.update_measured(setpoint=0.0, measurement=-3.0, dt_s=DT)
    assert status == PidStatus.ok
    assert out.output == 1.0
    assert out.p_term == pytest.approx(3.0)
    assert out.saturated


def test_bad_time_step_is_safe() -> None:
    pid = Pid(PidParameters(ki=1.0))
    pid.update(0.2, DT)
    for dt in (0.0, -0.1, math.nan):
        out, status = pid.update_measured(0.0, -0.1, dt)
        assert status == PidStatus.invalid_time_step
        assert math.isfinite(out.output)
        assert out.d_term == 0.0
    assert pid.integral == pytest.approx(0.2)


def test_reset() -> None:
    pid = wide()
    pid.update(0.0, DT)
    pid.update(0.5, DT)
    pid.reset()
    assert pid.update(0.5, DT) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"kp": -1.0}, "kp"),
        ({"nominal_dt_s": 0.0}, "nominal_dt_s"),
        ({"output_min": 5.0}, "output_min"),
    ],
)
def test_bad_parameters_raise_naming_the_value(kwargs: dict[str, float], name: str) -> None:
    with pytest.raises(ValueError, match=rf"PidParameters\.{name} = "):
        Pid(PidParameters(**kwargs))
    with pytest.raises(ValueError, match=rf"PidParameters\.{name} = "):
        PidParameters(**kwargs).validate()


def test_keyword_defaults_are_the_cores() -> None:
    """Keywords left out keep the C++ struct's defaults; positional values are refused."""
    p = PidParameters(ki=0.5)
    assert (p.kp, p.ki, p.kd, p.output_min, p.output_max) == (1.0, 0.5, 1.0, -1.0, 1.0)
    with pytest.raises(TypeError):
        PidParameters(1.0)  # type: ignore[misc]


def test_mix_wheels() -> None:
    assert mix_wheels(0.6, 0.2) == pytest.approx((0.8, 0.4))
    assert mix_wheels(0.6, 0.7) == pytest.approx((1.0, -0.1))
    assert mix_wheels(0.6, -0.2, limit=0.5) == pytest.approx((0.4, 0.5))
    with pytest.raises(ValueError, match="limit"):
        mix_wheels(0.6, 0.1, limit=0.0)
    with pytest.raises(ValueError, match="limit = inf must be finite"):
        mix_wheels(0.6, 0.1, limit=math.inf)
