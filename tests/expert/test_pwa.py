"""PWA tables: the thesis's Tables 7/8 and least-squares fits with any number of regions."""

from __future__ import annotations

import numpy as np
import pytest

from expert import fit_pwa, solve, thesis_pwa
from expert.pwa import speed_function, time_function


def test_thesis_tables_as_spec_states() -> None:
    p = thesis_pwa()
    assert p.borders == (0.0, 145.0, 800.0, 1250.0)
    assert float(p.time(145.0, region=np.array(0))) == pytest.approx(0.0235, abs=1e-4)
    assert float(time_function(145.0)) == pytest.approx(0.0294, abs=1e-4)  # −20 %


@pytest.mark.parametrize("n", [1, 2, 4, 6])
def test_fit_improves_with_regions(n: int) -> None:
    p = fit_pwa(n)
    assert p.n_regions == n and p.borders[0] == 0.0 and p.borders[-1] == 1250.0
    E = np.linspace(1.0, 1250.0, 500)
    err = np.abs(p.time(E) / time_function(E) - 1).mean()
    more = fit_pwa(n + 2)
    assert np.abs(more.time(E) / time_function(E) - 1).mean() < err
    speed_err = np.abs(p.speed(E) / speed_function(E) - 1).mean()
    assert np.abs(more.speed(E) / speed_function(E) - 1).mean() < speed_err


def test_fit_with_given_borders_and_errors() -> None:
    p = fit_pwa(3, borders=(145.0, 800.0))
    assert p.borders == (0.0, 145.0, 800.0, 1250.0)
    with pytest.raises(ValueError, match="inner borders"):
        fit_pwa(3, borders=(145.0,))
    with pytest.raises(ValueError, match="positive integer"):
        fit_pwa(0)


def test_fitted_tables_solve_and_overestimate_standstill_time() -> None:
    """A least-squares fit near E = 0 gives f(0) far above Table 7's 0.0746, so the trapezoid
    rule overcounts the standstill segments: such plans arrive EARLY under exact dynamics
    (route 1 with 8 regions: about 260 s early) — the thesis's f(0) is a tuned value."""
    from expert import validate

    plan = solve("thesis-1", pwa_regions=8)
    assert plan.optimal and plan.pwa.n_regions == 8
    assert plan.pwa.time.intercepts[0] > 0.0746
    assert validate(plan).lateness < -100.0
