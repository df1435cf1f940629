"""Tests of ganvo_lite.checks.cmp: the printed verdict depends only on the arguments; failures raise."""
import numpy as np
import pytest
import torch

from ganvo_lite.checks import cmp


def test_verdict_text_is_independent_of_the_actual_difference(capsys):
    # bit-identical and 1e-9 apart print the same line (bit-exactness differs between CPUs)
    cmp("a", np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    cmp("a", np.array([1.0, 2.0]) + 1e-9, np.array([1.0, 2.0]))
    lines = capsys.readouterr().out.splitlines()
    assert lines == ["a: close (|diff| <= 1e-06)"] * 2


def test_equal_and_relative_verdicts(capsys):
    cmp("ints", [1, 2, 3], np.array([1.0, 2.0, 3.0]), atol=0)
    cmp("rel", 1000.0 + 1e-3, 1000.0, atol=0, rtol=1e-5)
    cmp("both", 1.0, 1.0, atol=1e-9, rtol=1e-6)
    assert capsys.readouterr().out.splitlines() == [
        "ints: equal", "rel: close (|diff| <= 1e-05 |ref|)", "both: close (|diff| <= 1e-09 + 1e-06 |ref|)"]


def test_not_close_raises_with_largest_difference_and_index():
    ref = np.zeros((2, 3))
    ours = ref.copy()
    ours[1, 2] = 0.5
    ours[0, 0] = 1e-7  # within atol
    with pytest.raises(AssertionError, match=r"x: NOT close .*1 of 6 .*5\.000e-01 at index \(1, 2\)"):
        cmp("x", ours, ref)
    with pytest.raises(AssertionError, match="NOT equal"):
        cmp("y", [1.0], [np.nextafter(1.0, 2.0)], atol=0)


def test_shapes_must_match_no_broadcasting():
    with pytest.raises(AssertionError, match=r"shapes differ, ours \(3,\) vs reference \(1, 3\)"):
        cmp("s", np.zeros(3), np.zeros((1, 3)))


def test_torch_with_grad_nan_and_inf(capsys):
    t = torch.tensor([1.0, float("nan"), float("inf")], requires_grad=True) * 1.0
    cmp("t", t, np.array([1.0, np.nan, np.inf]))
    assert capsys.readouterr().out == "t: close (|diff| <= 1e-06)\n"
    with pytest.raises(AssertionError):
        cmp("nan vs number", [np.nan], [0.0])
    with pytest.raises(AssertionError):
        cmp("inf vs -inf", [np.inf], [-np.inf])
    with pytest.raises(ValueError, match="atol and rtol"):
        cmp("neg", 1.0, 1.0, atol=-1)
