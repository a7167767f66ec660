"""P and PI controllers in the paper's form u = Kc (e + Ki ∫e)."""

import pytest

from rowpilot.control import PController, PIController


def test_pi_with_the_paper_gains():
    pi = PIController(kc=-2.0, ki=0.5)
    assert pi.update(0.1, 0.1) == pytest.approx(-2.0 * (0.1 + 0.5 * 0.01))
    assert pi.update(0.1, 0.1) == pytest.approx(-2.0 * (0.1 + 0.5 * 0.02))
    pi.reset()
    assert pi.update(0.0, 0.1) == 0.0


def test_pi_anti_windup_keeps_the_integral_bounded_while_saturated():
    pi = PIController(kc=-2.0, ki=0.5, limit=0.5)
    for _ in range(100):
        assert pi.update(1.0, 0.1) == -0.5
    assert pi.integral == pytest.approx(0.0)  # never integrated while pushing further out
    # Once the error reverses, the output leaves saturation at once.
    assert pi.update(-0.1, 0.1) == pytest.approx(-2.0 * (-0.1 + 0.5 * -0.01))


def test_p_controller_clamps():
    p = PController(kc=-2.0, limit=1.0)
    assert p.update(0.2) == pytest.approx(-0.4)
    assert p.update(3.0) == -1.0
