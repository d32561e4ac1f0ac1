"""The plant's two integrators agree bit for bit: ``advance`` (readable: derivatives + RK4
step, eqs (1)-(9)) and ``advance_fast`` (the inlined one the FMU runs). A unit test on the
laws in sources/agv_laws (the orchestrator never imports them; the tests may)."""

import math
import random

import pytest

from agv_laws import plant


@pytest.mark.parametrize("limits", [(-math.inf, math.inf), (-math.pi / 2, math.pi / 2)])
def test_inlined_rk4_is_bitwise_the_reference(limits):
    p = plant.PlantParams(gamma_min=limits[0], gamma_max=limits[1])
    k = plant.constants(p)
    rng = random.Random(3)
    x_ref = plant.initial_state(p, 0.3, -0.2, 0.4)
    x_fast = list(x_ref)
    gamma = 0.0
    for n in range(3000):
        M_L, M_R = rng.uniform(-3, 3), rng.uniform(-3, 3)
        h = rng.choice((1e-3, 2e-3, 2.5e-3))
        x_ref = plant.advance(p, x_ref, M_L, M_R, h, 1e-3)
        x_fast = plant.advance_fast(k, x_fast, M_L, M_R, h, 1e-3)
        assert list(x_fast) == list(x_ref), n  # identical floats, not merely close
        gamma = max(gamma, abs(x_ref[4] - x_ref[7]))
    assert max(abs(v) for v in x_ref) > 0.5  # the test really moved the vehicle
    if math.isfinite(limits[1]):
        assert gamma == limits[1]  # the steering clamp of Algorithm 1 was exercised
