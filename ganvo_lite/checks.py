"""The one check the notebooks use to compare a from-scratch result with the library's.

:func:`cmp` prints a single verdict line whose text depends only on the arguments, never on how close
the two results happen to be (bit-exactness and the last digits differ between CPUs and vector kernels),
so a notebook's stored output is the same on every machine. When the results are not close it raises
``AssertionError`` with the largest difference and where it is.
"""
from __future__ import annotations

import numpy as np

__all__ = ["cmp"]


def _as_float64(x, name: str) -> np.ndarray:
    """numpy / torch (any device, with or without grad) / list / scalar -> float64 ndarray."""
    if hasattr(x, "detach"):  # a torch tensor; no torch import needed here
        x = x.detach().cpu()
        if x.dtype.is_complex:
            raise TypeError(f"{name}: complex tensors are not compared")
        x = x.double().numpy()
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name}: cannot be read as numbers ({type(x).__name__})") from exc


def _tolerance_text(atol: float, rtol: float) -> str:
    if atol == 0 and rtol == 0:
        return "equal"
    parts = ([f"{atol:.0e}"] if atol else []) + ([f"{rtol:.0e} |ref|"] if rtol else [])
    return f"close (|diff| <= {' + '.join(parts)})"


def cmp(name: str, ours, reference, atol: float = 1e-6, rtol: float = 0.0) -> None:
    """Check ``|ours - reference| <= atol + rtol * |reference|`` everywhere and print one verdict line.

    Args:
        name: what is compared (printed).
        ours: the hand-built result; any shape, numpy / torch / nested lists / a number.
        reference: the library's (or an independent) result, the same shape (no broadcasting: a shape
            mismatch is a bug to see, not to hide).
        atol, rtol: absolute and relative tolerance; ``atol=rtol=0`` asks for equal values.
            NaN counts as equal to NaN at the same place (masked pixels in error maps).
    Prints:
        ``"<name>: equal"`` or ``"<name>: close (|diff| <= 1e-06)"`` - the same text on every machine.
    Raises:
        AssertionError: shapes differ, or some element is further apart than the tolerance (the message
            gives the largest difference and its index).
    """
    if atol < 0 or rtol < 0:
        raise ValueError(f"atol and rtol must be >= 0, got atol={atol}, rtol={rtol}")
    a, b = _as_float64(ours, f"{name} (ours)"), _as_float64(reference, f"{name} (reference)")
    if a.shape != b.shape:
        raise AssertionError(f"{name}: shapes differ, ours {a.shape} vs reference {b.shape}")
    both_nan = np.isnan(a) & np.isnan(b)
    with np.errstate(invalid="ignore"):
        diff = np.abs(a - b)
        ok = both_nan | (diff <= atol + rtol * np.abs(b)) | (a == b)  # a == b: equal infinities
    if not ok.all():
        bad = np.where(ok, -np.inf, np.nan_to_num(diff, nan=np.inf))
        idx = np.unravel_index(int(np.argmax(bad)), a.shape) if a.ndim else ()
        raise AssertionError(f"{name}: NOT {_tolerance_text(atol, rtol)}: {int((~ok).sum())} of {a.size} "
                             f"elements differ, largest |diff| {float(bad[idx]):.3e} at index {tuple(map(int, idx))} "
                             f"(ours {float(a[idx])!r}, reference {float(b[idx])!r})")
    print(f"{name}: {_tolerance_text(atol, rtol)}")
