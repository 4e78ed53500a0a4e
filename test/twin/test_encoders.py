"""The fixed-layout JointState encoder of every tick against the general encoder.

``JointStateLayout.encode`` takes the bytes of numpy float64 arrays directly; anything
else (lists, other dtypes or byte orders, other lengths) goes the general way. Both
must give :func:`encode_joint_state`'s bytes, which rclpy's deserialization checks in
test/ros/test_node_messages.py.
"""

import math

import numpy as np

from planetary_twin.twin import messages


def _cases(n: int, rng: np.random.Generator) -> list[tuple]:
    odd = np.array([math.nan, -0.0, math.inf, -math.inf, 5e-324, -1.5, 1e300, 0.0])
    base = [rng.standard_normal(n) * 10.0 ** rng.integers(-5, 8, n) for _ in range(3)]
    wide = rng.standard_normal((3, 2 * n))
    return [
        tuple(base),
        tuple(np.resize(odd, n) for _ in range(3)),
        (base[0].reshape(1, n), base[1], base[2]),  # 2-D: C order, as reshape(-1)
        (wide[0, ::2], wide[1, 1::2], wide[2, :n]),  # strided views
        (base[0].astype(">f8"), base[1], base[2]),  # big-endian
        (base[0].astype(np.float32), base[1], base[2]),  # another dtype
        (list(base[0]), tuple(base[1]), base[2]),  # sequences
        ([], [], base[2]),  # another layout: the general encoder
    ]


def test_layout_gives_the_general_encoders_bytes():
    rng = np.random.default_rng(18)
    for names in ([], ["a"], ["sun_planet_1", "ring_planet_1"], [f"m{k}" for k in range(8)]):
        layout = messages.JointStateLayout(names)
        for stamp in (0, 1, 1_700_000_000_123_456_789, messages.STAMP_MAX_NS):
            for arrays in _cases(len(names), rng):
                want = messages.encode_joint_state(
                    stamp, names, *[np.asarray(a, dtype=float).reshape(-1) for a in arrays]
                )
                assert layout.encode(stamp, *arrays) == want


def test_mesh_forces_of_a_snapshot_is_the_general_encoding():
    """mesh_forces as the pipeline calls it, on rows of one array as the stepper's
    snapshot holds them."""
    from types import SimpleNamespace

    rows = np.random.default_rng(3).standard_normal((4, 6))
    snap = SimpleNamespace(deflection=rows[1], deflection_rate=rows[2], force=rows[0])
    names = [f"sun_planet_{j}" for j in (1, 2, 3)] + [f"ring_planet_{j}" for j in (1, 2, 3)]
    want = messages.encode_joint_state(123, names, rows[1], rows[2], rows[0])
    assert messages.mesh_forces(123, names, snap) == want
