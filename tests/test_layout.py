"""The flat layouts generated from their declarations (usv_envs.core.layout)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from usv_envs.core.layout import Block, picker, size_function, views_function
from usv_envs.core.state import (
    SEA_SIZE,
    SEA_TABLE_AT,
    STATE_BLOCKS,
    SeaKernelParams,
    SimState,
    pack_params,
    sea_row,
    state_size,
    unpack_params,
)
from usv_envs.model.params import VesselParams, controller_params
from usv_envs.model.weather import weather_params
from usv_envs.model.wind import WindParams

BLOCKS = (Block("a", ("n", 2), "first"), Block("b", (3,), "second"), Block("c", ("n",), "third"))
views = views_function("example_views", BLOCKS, ("n",), "Example views.")
pick = picker(BLOCKS, ("c", "a"))


@njit
def _compiled(buf, n):
    a, b, c = views(buf, n)
    c2, a2 = pick((a, b, c))
    return a.sum(), b.sum(), c.sum(), c2.shape[0], a2.shape[1]


def test_views_cut_consecutive_blocks_in_python_and_compiled():
    n = 4
    buf = np.arange(float(size_function(BLOCKS, ("n",))(n)))
    assert buf.size == 4 * 2 + 3 + 4
    a, b, c = views(buf, n)
    np.testing.assert_array_equal(a, buf[:8].reshape(4, 2))
    np.testing.assert_array_equal(b, buf[8:11])
    np.testing.assert_array_equal(c, buf[11:])
    a[0, 0] = 100.0  # a view, not a copy
    assert buf[0] == 100.0
    assert _compiled(buf, n) == (a.sum(), b.sum(), c.sum(), 4, 2)


def test_declarations_are_checked():
    with pytest.raises(ValueError, match="dimension 'm'"):
        views_function("bad", (Block("x", ("m",)),), ("n",), "")
    with pytest.raises(ValueError, match="no block 'z'"):
        picker(BLOCKS, ("z",))


def test_the_state_fields_are_the_declared_blocks():
    st = SimState.empty(2, 3, 4)
    dims = {"n_envs": 2, "n_vessels": 3, "max_segments": 4}
    for block in STATE_BLOCKS:
        shape = tuple(dims.get(d, d) for d in block.shape)
        assert getattr(st, block.name).shape == shape, block.name
        assert np.shares_memory(getattr(st, block.name), st.buf)
    assert st.buf.size == state_size(2, 3, 4)


def test_packed_parameters_read_back_as_the_records():
    plant = VesselParams()
    model = plant.scaled(0.9, 1.1)
    gains = controller_params(heading_law="printed", rd_source="numerical", k_s=0.3)
    sea = SeaKernelParams(
        True,
        np.array([[0.9, 0.1], [-0.2, 0.8]]),
        np.array([[1.0, 0.0], [0.5, 0.7]]),
        np.array([0.1, 0.2, 0.3]),
        np.array([1.0, 2.0, 3.0]),
        np.array([-1.0, 0.0, 1.0]),
    )
    table = [sea._replace(enabled=False, sqrt_q=sea.sqrt_q + c) for c in range(3)]
    weather = weather_params(0.1, {"speed_std": 0.2, "time_constant": 50.0})
    wind = WindParams(c_n=-0.1)
    # The sea's arrays are views of the packed array.
    packed = pack_params(plant, model, gains, sea, table, weather, wind)
    p, m, g, s, w, a = unpack_params(packed)
    assert p == plant and m == model and w == weather and a == wind
    assert g == gains and isinstance(g.observer, bool) and isinstance(g.rd_source, int)
    assert s.enabled is True and w.enabled is True
    rows = [sea_row(packed, SEA_TABLE_AT + c * SEA_SIZE) for c in range(3)]
    for read, given in zip([s, *rows], [sea, *table], strict=True):
        assert read.enabled is given.enabled
        for name in ("phi", "chol", "sqrt_q", "force_gain", "force_bias"):
            np.testing.assert_array_equal(getattr(read, name), getattr(given, name))


def test_vessel_entries_read_per_env_and_per_vessel_blocks_by_name():
    """vessel_entries gives vessel i of env b its env's entries of an (n_envs, k) block and
    its own of an (n_envs, n_vessels, k) block: as a record by block name, or flat; the same
    compiled as in Python. Other shapes are refused when the reader is generated."""
    from typing import NamedTuple

    from usv_envs.core.layout import vessel_entries

    blocks = (Block("wind", ("n_envs", 2)), Block("gain", ("n_envs", "n_vessels", 3)))

    class Record(NamedTuple):
        wind: tuple
        gain: tuple

    read = vessel_entries("read_example", blocks, Record)
    flat = vessel_entries("flat_example", blocks)
    wind = np.arange(4.0).reshape(2, 2)
    gain = np.arange(18.0).reshape(2, 3, 3) + 100.0

    @njit
    def compiled(views, b, i):
        return read(views, b, i).gain[2], flat(views, b, i)

    record = read((wind, gain), 1, 2)
    assert record.wind == (2.0, 3.0) and record.gain == (115.0, 116.0, 117.0)
    assert flat((wind, gain), 1, 2) == (2.0, 3.0, 115.0, 116.0, 117.0)
    assert compiled((wind, gain), 1, 2) == (117.0, (2.0, 3.0, 115.0, 116.0, 117.0))
    with pytest.raises(ValueError, match="is not"):
        vessel_entries("bad", (Block("grid", ("n_envs", 4, 4)),))
