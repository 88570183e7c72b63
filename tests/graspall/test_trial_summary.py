"""The trial summary: success intervals, the basket decision's accuracy, and failure reasons that say whose fault."""
from __future__ import annotations

import pytest

from graspall.trials import summarise, wilson_interval

BINS = [[0, 40], [40, 80]]


def _row(bin_, success, predicted, target, lifted, reason=""):
    return {"bin": bin_, "round": 0, "success": success, "predicted": predicted, "target": target, "lifted": lifted,
            "reason": reason, "seconds": {"act": 1.0}}


def test_wilson_intervals_hold_the_rate_and_stay_in_zero_one():
    lo, hi = wilson_interval(60, 135)
    assert lo == pytest.approx(0.3633, abs=1e-4) and hi == pytest.approx(0.5287, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) is None


def test_the_summary_scores_the_basket_decision_and_names_whose_fault_a_wrong_basket_was():
    rows = [_row("0-40", True, "sock", "sock", "sock"),
            _row("0-40", False, "glove", "sock", "sock", "a sock was put in the glove basket"),
            _row("40-80", False, "top", "top", "tie", "a tie was put in the top basket"),
            _row("40-80", False, None, None, None, "the segmentation showed no garment, though one was left"),
            _row("40-80", False, "glove", "glove", "glove", "the glove cloth blew up in the simulation")]
    s = summarise(rows, BINS, 1)
    assert s["category_decision"]["0-40"] == {"looks": 2, "correct": 1}
    assert s["category_decision"]["all"] == {"looks": 4, "correct": 3}  # no decision without a basket
    assert s["failure_reasons"]["the grasped garment was named wrongly (wrong basket)"] == 1
    assert s["failure_reasons"]["the pinch lifted another garment (wrong basket)"] == 1
    assert s["failure_reasons"]["a cloth blew up in the simulation"] == 1  # the simulator's fault, named apart
    assert s["per_bin"]["0-40"]["success_ci95"] == wilson_interval(1, 2)


def test_the_overall_share_prints_as_successes_over_attempts_to_one_decimal():
    # 92/135 is 68.148%: a share kept to four digits (0.6815) would print as 68.2
    rows = [_row("0-40", i < 92, "sock", "sock", "sock") for i in range(135)]
    assert f"{100 * summarise(rows, BINS, 1)['success_rate']:.1f}" == "68.1"


def test_garments_carried_along_are_counted_and_a_success_that_missorts_one_is_not_a_sorted_one():
    skirt_in_scarf = {"garment": "skirt", "basket": "scarf", "inside": 0.8, "landed": True}
    sock_in_own = {"garment": "sock", "basket": "sock", "inside": 0.9, "landed": True}
    tie_on_floor = {"garment": "tie", "basket": None, "inside": 0.0, "landed": False}
    rows = [{**_row("0-40", True, "scarf", "scarf", "scarf"), "carried_along": [skirt_in_scarf]},
            {**_row("0-40", True, "sock", "sock", "sock"), "carried_along": [sock_in_own]},
            {**_row("40-80", True, "top", "top", "top"), "carried_along": []},
            {**_row("40-80", False, "top", "top", "top", "only 40% of the top landed in its basket"),
             "carried_along": [tie_on_floor]}]
    c = summarise(rows, BINS, 1)["carried_along"]
    assert c["attempts_carrying"] == 3 and c["garments"] == 3
    assert (c["into_their_own_basket"], c["into_another_basket"], c["onto_the_floor"]) == (1, 1, 1)
    assert c["sorted_successes"] == 2 and c["attempts_known"] == 4  # the scarf's success put a skirt astray
    assert summarise([_row("0-40", True, "sock", "sock", "sock")], BINS, 1)["carried_along"] is None  # a real cell
