"""The state tables' component-major ("columns") fields: [n, 3] in Python, [3, n] in kernels."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from nldem.state import BondState, ContactArrays, ParticleState


def _bonds(nb=4):
    return BondState(i=np.arange(nb), j=np.arange(nb) + 1, d0=np.ones(nb), area=np.ones(nb))


def test_a_columns_field_is_rows_in_python_and_columns_in_the_kernel_view():
    b = _bonds()
    assert b.ft.shape == (4, 3) and b.cbond.shape == (4, 2)
    k = b.kernel()
    assert k.ft.shape == (3, 4) and k.ft.flags.c_contiguous
    assert k.cbond.shape == (2, 4) and k.cbond.flags.c_contiguous
    b.ft[2] = (1.0, 2.0, 3.0)  # one array: a write through the Python view is the kernel's
    assert tuple(k.ft[:, 2]) == (1.0, 2.0, 3.0)
    assert np.shares_memory(b.ft, k.ft)
    # particles keep [n, 3] rows in both
    p = ParticleState(x=np.zeros((5, 3)), r=np.ones(5))
    assert p.kernel().x.shape == (5, 3)


def test_assigning_a_columns_field_keeps_the_kernel_layout():
    b = _bonds()
    a = np.arange(12.0).reshape(4, 3)
    b.normal = a  # as the checkpoint restore and the set-up do
    assert b.normal.shape == (4, 3) and np.array_equal(b.normal, a)
    k = b.kernel().normal
    assert k.flags.c_contiguous and np.array_equal(k, a.T)
    assert not np.shares_memory(k, a)  # a copy, so the caller's array is not aliased


def test_given_columns_fields_are_shape_checked_by_name():
    with pytest.raises(ValueError, match=r"BondState.ft must have shape \(4, 3\)"):
        BondState(i=np.arange(4), j=np.arange(4) + 1, d0=np.ones(4), area=np.ones(4),
                  ft=np.zeros((3, 4)))


def test_the_contact_arrays_and_the_checkpoint_arrays_are_rows():
    c = ContactArrays(6, np.array([0, 1]), np.array([2, 3]))
    assert c.kernel().dw.shape == (3, 2) and c.dw.shape == (2, 3)
    arrays = _bonds().arrays()
    assert arrays["ft"].shape == (4, 3) and arrays["moment"].shape == (4, 3)


@njit(cache=False)
def _component(ft, c, b):
    return ft[c, b]


def test_a_kernel_indexes_component_then_bond():
    b = _bonds()
    b.ft[3] = (7.0, 8.0, 9.0)
    assert _component(b.kernel().ft, 1, 3) == 8.0
