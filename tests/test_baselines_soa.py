"""The SoA baseline: the published row, its closed-form shares and robustness."""

from __future__ import annotations

import math

import pytest

from prosky.baselines.soa import soa, soa_position
from prosky.sim import presets

pytestmark = pytest.mark.usefixtures("one_thread")

PUBLISHED_SOA = {0.0: 23.08, 0.5: 22.88, 1.0: 22.58, 1.5: 22.13, 2.0: 21.42, 2.5: 20.22}


@pytest.mark.parametrize("r,expected", sorted(PUBLISHED_SOA.items()))
def test_published_soa_row(r: float, expected: float) -> None:
    out = soa(presets.reference_code(rmin=r))
    assert round(out["sum_rate_gbps"], 2) == expected
    assert out["feasible"]


def test_soa_keys_and_static_values() -> None:
    out = soa(presets.reference_code(rmin=1.0))
    for k in ("sum_rate_gbps", "se_bps_hz", "ee_gbit_per_joule", "rates", "position", "alpha", "feasible"):
        assert k in out
    assert out["position"] == [39.0, 49.0, 50.0]  # int() of the centroid (39.75, 49.25), as the code does
    assert math.isclose(out["se_bps_hz"], sum(out["rates"]))
    assert math.isclose(out["sum_rate_gbps"], out["se_bps_hz"] * 2.0)
    assert math.isclose(out["ee_gbit_per_joule"], out["sum_rate_gbps"] / (0.1 + 10.0))
    # the weak users (1 and 3) get exactly the share that meets rmin
    assert out["rates"][1] == pytest.approx(1.0, abs=1e-12)
    assert out["rates"][3] == pytest.approx(1.0, abs=1e-12)
    a = out["alpha"]
    assert a[0] + a[1] == pytest.approx(1.0) and a[2] + a[3] == pytest.approx(1.0)


def test_soa_infeasible_flagged() -> None:
    out = soa(presets.reference_code(rmin=3.0))  # the published table has no SoA value at r = 3
    assert not out["feasible"] and math.isfinite(out["sum_rate_gbps"])


def test_soa_paper_exact_centroid_and_altitude_clamp() -> None:
    assert soa_position(presets.paper()) == (0.5, 9.0, 50.0)
    assert soa_position(presets.paper(h_max=40.0, start=(0.0, 0.0, 20.0))) == (0.5, 9.0, 40.0)
    assert soa_position(presets.paper(), h=1.0)[2] == 10.0
    assert soa(presets.paper(), h=30.0)["position"][2] == 30.0


@pytest.mark.parametrize("n,pairing", [(1, "index"), (3, "index"), (5, "near_far"), (6, "near_far")])
def test_soa_any_layout(n: int, pairing: str) -> None:
    scn = presets.random_layout(seed=n, num_users=n, pairing=pairing, rmin=0.5)
    out = soa(scn)
    assert len(out["rates"]) == n and all(math.isfinite(v) for v in out["rates"])
    assert out["feasible"] == all(v >= 0.5 - 1e-9 for v in out["rates"])


@pytest.mark.parametrize("p", [-20.0, -5.0, 10.0, 30.0, 55.0, 80.0])
@pytest.mark.parametrize("preset", ["reference_code", "paper"])
def test_soa_no_nan_over_power(preset: str, p: float) -> None:
    out = soa(presets.get(preset, power_dbm=p, rmin=1.0))
    vals = [out["sum_rate_gbps"], out["ee_gbit_per_joule"], *out["rates"], *out["alpha"]]
    assert all(math.isfinite(v) for v in vals)


def test_soa_al_hourani_not_implemented() -> None:
    with pytest.raises(NotImplementedError, match="al_hourani"):
        soa(presets.paper(los_model="al_hourani"))


def test_soa_height_must_be_finite() -> None:
    with pytest.raises(ValueError, match="h: must be a finite number"):
        soa(presets.reference_code(), h=math.nan)


@pytest.mark.parametrize("r", [0.5, 1.0, 3.0])  # every user meets R_min at 0.5 and 1; at 3 the weak users
@pytest.mark.parametrize("kind", ["reference_code", "paper"])  # cannot
def test_soa_reports_its_reward_under_the_scenario_reward(kind: str, r: float) -> None:
    scn = presets.reference_code(rmin=r, reward=kind, w_r=8.0, w_s=50.0, w_u=3.0)
    out = soa(scn)
    assert out["reward"] == {"kind": kind, "w_r": 8.0, "w_s": 50.0, "w_u": 3.0}
    se = out["rates"]
    met = [v >= r - 1e-9 for v in se]  # at 0.5 the weak users' SE rounds to an ulp under R_min
    assert all(met) == out["feasible"] == (r < 3.0)
    unmet = [v for v, m in zip(se, met, strict=True) if not m]
    own = 3.0 * (sum(se) if kind == "reference_code" else sum(unmet))
    expected = 8.0 * sum(se) * all(met) + 50.0 * sum(met) + own
    assert out["mean_reward"] == pytest.approx(expected, rel=1e-12)
    assert out["steps_meeting_rmin"] == (scn.num_steps if all(met) else 0)



def test_a_preset_name_instead_of_a_scenario_is_refused_by_name() -> None:
    """The baselines' entry points take a Scenario; a preset's name (the usual slip) names the argument
    instead of failing on an attribute deep inside."""
    from prosky.baselines import oracle

    name = "reference_code"
    for call in (lambda: soa(name), lambda: soa_position(name), lambda: oracle.static_optimum(name),
                 lambda: oracle.episode_upper_bound(name), lambda: oracle.episode_bound_gbps(name),
                 lambda: oracle.fraction_of_bound(name, 1.0), lambda: oracle.evaluate(name)):
        with pytest.raises(TypeError, match=r"^scenario: expected a prosky.sim.Scenario "
                                            r"\(presets.get\(name\) makes one\), got str$"):
            call()
