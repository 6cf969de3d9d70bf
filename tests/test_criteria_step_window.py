"""The criteria's step-end error judges each reference step on the 0.5 s before the next step of its channel,
and not on the next step's first sample."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from helirobust.heli.flight.criteria import _step_errors


def test_a_lagging_state_that_settled_has_no_step_end_error():
    # Closed form: r steps 0 -> 1 at 1 s and 1 -> 3 at 2 s; the state follows it one sample late (a continuous
    # state cannot jump with its reference). It has settled at 1 before 2 s, so the first step's end error is 0.
    # A window that took in the sample at 2 s would see r = 3 there: (49 * 1 + 3) / 50 = 1.04, an error of
    # 0.04 / 1.04 = 3.8 %.
    dt = 0.01
    t = np.round(np.arange(0.0, 3.0 + dt / 2, dt), 10)
    r = np.where(t < 1.0, 0.0, np.where(t < 2.0, 1.0, 3.0))
    x = np.concatenate([[0.0], r[:-1]])
    result = SimpleNamespace(t=t, outputs={"z": x}, references={"z": r})
    scenario = SimpleNamespace(references=[SimpleNamespace(channel="z", times_s=(1.0, 2.0))])
    errors = _step_errors(result, scenario, t_stop=3.0)
    assert errors["z@1"] == pytest.approx(0.0, abs=1e-12)
    assert errors["z@2"] == pytest.approx(0.0, abs=1e-12)
