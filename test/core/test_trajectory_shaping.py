"""core/trajectory_shaping: whole trajectories shaped as a JointTrajectoryController runs them."""

from __future__ import annotations

import numpy as np
import pytest

from shaped_control.core.discrete import DiscreteShaper
from shaped_control.core.errors import ConfigError
from shaped_control.core.joint_shapers import design_joint_shapers, joint_rows
from shaped_control.core.jtc_interpolation import Knots, sample
from shaped_control.core.plant import TwoMassParams, TwoMassPlant
from shaped_control.core.trajectory_shaping import TrajectoryShaper, read_trajectory

NS = 1_000_000_000
DT = 0.01
JOINTS = ("shoulder", "elbow", "wrist")


def joint_values(designs: dict[str, dict]) -> dict[str, object]:
    """Every joint's shaper parameters: the table's defaults with ``designs`` on top."""
    values: dict[str, object] = {}
    for joint, design in designs.items():
        values.update({spec.name: spec.default for spec in joint_rows(joint)})
        values.update({f"{joint}.{name}": value for name, value in design.items()})
    return values


DESIGNS = {
    "shoulder": {"type": "zvd", "wn_rad_s": 6.0, "zeta": 0.05},
    "elbow": {"type": "ei", "wn_rad_s": 11.0, "zeta": 0.02},
    "wrist": {"type": "none"},
}


def shapers(designs: dict[str, dict] = DESIGNS, dt: float = DT) -> tuple[DiscreteShaper, ...]:
    return design_joint_shapers(joint_values(designs), tuple(designs), dt)


def points(kind: str, n: int = 6, end: float = 2.0, seed: int = 3):
    """(times_ns, positions, velocities, accelerations) of a random trajectory ending at rest."""
    rng = np.random.default_rng(seed)
    times = np.round(np.cumsum(rng.uniform(0.2, 0.5, n)) * NS).astype(np.int64)
    positions = rng.uniform(-end, end, (n, len(JOINTS)))
    velocities = rng.uniform(-1.0, 1.0, (n, len(JOINTS)))
    accelerations = rng.uniform(-2.0, 2.0, (n, len(JOINTS)))
    velocities[-1] = accelerations[-1] = 0.0
    empty = [[] for _ in range(n)]
    return (
        times.tolist(),
        positions.tolist(),
        velocities.tolist() if kind != "linear" else empty,
        accelerations.tolist() if kind == "quintic" else empty,
    )


def command(fields, names=JOINTS, stamp_ns: int = 0, max_points: int = 10_000):
    return read_trajectory((stamp_ns, "base_link"), names, fields, JOINTS, max_points)


def offline(knots: Knots, shaper: DiscreteShaper, count: int, column: int) -> np.ndarray:
    """Plain numpy: the input as the controller samples it, convolved with the dense kernel."""
    raw = sample(knots, np.arange(count) * DT)
    kernel = np.zeros(shaper.length)
    kernel[shaper.delays] = shaper.amplitudes
    out = []
    rest = (raw.positions[0, column], 0.0, 0.0)  # at rest before the start
    for channel, before in zip(
        (raw.positions, raw.velocities, raw.accelerations), rest, strict=True
    ):
        signal = np.concatenate((np.full(shaper.length - 1, before), channel[:, column]))
        out.append(np.convolve(signal, kernel)[shaper.length - 1 : shaper.length - 1 + count])
    return np.stack(out, axis=1)


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_the_output_sampled_as_the_controller_does_equals_the_offline_convolution(kind):
    trajectory = command(points(kind))
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    shaped = shaper.shape(trajectory, now_ns=5 * NS)
    assert shaped.joint_names == JOINTS and shaped.frame_id == "base_link" and shaped.stamp_ns == 0
    times_s = shaped.times_from_start_ns / NS
    out = shaped.samples
    executed = sample(Knots(times_s, out.positions, out.velocities, out.accelerations), times_s)
    # the first point is at t > 0: the joints start from rest at it (nothing else is known)
    anchored = trajectory.knots.with_anchor(0.0, _rest_at_first(trajectory.knots))
    for column, joint_shaper in enumerate(shaper.shapers):
        expected = offline(anchored, joint_shaper, len(times_s), column)
        got = np.stack(
            [
                executed.positions[:, column],
                executed.velocities[:, column],
                executed.accelerations[:, column],
            ],
            1,
        )
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-9)


def _rest_at_first(knots: Knots):
    from shaped_control.core.jtc_interpolation import JointSamples

    zero = np.zeros(knots.positions.shape[1])
    return JointSamples(knots.positions[0], zero, zero)


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_the_last_sample_is_the_inputs_final_position_exactly_and_at_rest(kind):
    fields = points(kind)
    shaped = TrajectoryShaper(JOINTS, shapers(), DT, 100_000).shape(command(fields), 0)
    assert shaped.samples.positions[-1].tolist() == fields[1][-1]
    assert not shaped.samples.velocities[-1].any() and not shaped.samples.accelerations[-1].any()


def test_positions_velocities_and_accelerations_agree():
    """Each step of a channel is the trapezoid of its derivative as closely as in the input."""
    dt = 0.001
    trajectory = command(points("quintic"))
    shaped = TrajectoryShaper(JOINTS, shapers(dt=dt), dt, 100_000).shape(trajectory, 0)
    anchored = trajectory.knots.with_anchor(0.0, _rest_at_first(trajectory.knots))
    raw = sample(anchored, shaped.times_from_start_ns / NS)

    def mismatch(samples) -> np.ndarray:
        p, v, a = samples.positions, samples.velocities, samples.accelerations
        first = np.abs(np.diff(p, axis=0) - (v[1:] + v[:-1]) / 2 * dt).max(axis=0)
        second = np.abs(np.diff(v, axis=0) - (a[1:] + a[:-1]) / 2 * dt).max(axis=0)
        return np.concatenate((first, second))

    # a shaped sample is a convex sum of input samples: its mismatch is at most the input's
    assert np.all(mismatch(shaped.samples) <= mismatch(raw) + 1e-12)
    assert np.all(mismatch(raw) < 2e-3)


def test_the_message_joint_order_is_kept_and_each_joint_keeps_its_shaper():
    fields = points("cubic")
    order = [2, 0, 1]
    swapped = (
        tuple(fields[0]),
        [[row[i] for i in order] for row in fields[1]],
        [[row[i] for i in order] for row in fields[2]],
        fields[3],
    )
    names = tuple(JOINTS[i] for i in order)
    straight = TrajectoryShaper(JOINTS, shapers(), DT, 100_000).shape(command(fields), 0)
    mixed = TrajectoryShaper(JOINTS, shapers(), DT, 100_000).shape(command(swapped, names), 0)
    assert mixed.joint_names == names
    np.testing.assert_array_equal(mixed.samples.positions, straight.samples.positions[:, order])


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_a_replacement_continues_from_the_shaped_output_without_a_jump(kind):
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    first = shaper.shape(command(points(kind, seed=1)), now_ns=10 * NS)
    arrival = 10 * NS + 1_234_567_000  # between two samples of the first
    second = shaper.shape(command(points(kind, seed=2)), now_ns=arrival)
    splice = 10 * NS + 1_240_000_000  # the next sample of the first's grid
    assert second.times_from_start_ns[0] == splice - arrival
    index = (splice - 10 * NS) // round(DT * NS)
    for channel in ("positions", "velocities"):
        np.testing.assert_allclose(
            getattr(second.samples, channel)[0], getattr(first.samples, channel)[index], atol=1e-12
        )
    # and the next samples move on by one step's worth, not a jump
    step = np.abs(second.samples.positions[1] - second.samples.positions[0])
    assert np.all(step <= np.abs(first.samples.velocities[index]) * DT + 0.05)


def test_a_future_stamp_keeps_the_running_command_until_it():
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    first = shaper.shape(command(points("cubic", seed=1)), now_ns=0)
    second = shaper.shape(
        command(points("cubic", seed=2), stamp_ns=700_000_000), now_ns=200_000_000
    )
    assert second.stamp_ns == 700_000_000 and second.times_from_start_ns[0] == 0
    np.testing.assert_allclose(second.samples.positions[0], first.samples.positions[70], atol=1e-12)


def test_a_trajectory_wholly_in_the_past_is_refused():
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    shaper.shape(command(points("linear")), now_ns=100 * NS)
    with pytest.raises(
        ConfigError, match=r"time_from_start=.* is due at or before the start of shaping"
    ):
        shaper.shape(command(points("linear"), stamp_ns=NS), now_ns=100 * NS)


def test_a_change_of_shaper_applies_from_the_next_trajectory_from_rest():
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    shaper.shape(command(points("cubic")), now_ns=0)
    other = shapers({**DESIGNS, "wrist": {"type": "zv", "wn_rad_s": 20.0}})
    shaper.retarget(other)
    replacing = shaper.shape(command(points("cubic", seed=4)), now_ns=NS)
    assert shaper.shapers == other and replacing.samples.positions.shape[0] > 0
    later = shaper.shape(command(points("cubic", seed=5)), now_ns=100 * NS)
    fresh = TrajectoryShaper(JOINTS, other, DT, 100_000)
    fresh.set_rest(replacing.samples.positions[-1])
    np.testing.assert_array_equal(
        later.samples.positions,
        fresh.shape(command(points("cubic", seed=5)), 100 * NS).samples.positions,
    )


def bad(fields, **change):
    times, positions, velocities, accelerations = (
        list(map(list, f)) if i else list(f) for i, f in enumerate(fields)
    )
    given = {
        "times": times,
        "positions": positions,
        "velocities": velocities,
        "accelerations": accelerations,
    }
    given.update(change)
    return given["times"], given["positions"], given["velocities"], given["accelerations"]


@pytest.mark.parametrize(
    ("names", "change", "message"),
    [
        ((), {}, r"joint_names=\[\] is empty"),
        (("shoulder", "elbow", "elbow"), {}, r"joint_names\[2\]='elbow' repeats joint_names\[1\]"),
        (
            ("shoulder", "elbow", "knee"),
            {},
            r"joint_names\[2\]='knee' is not a joint of the shaper",
        ),
        (("shoulder", "elbow"), {}, r"joint 'wrist' of the params is not in joint_names"),
        (JOINTS, {"times": []}, r"points=\[\] is empty"),
        (
            JOINTS,
            {"times": [0, 5, 5, 9, 10, 11]},
            r"points\[2\].time_from_start=5e-09 s is not after points\[1\]",
        ),
        (
            JOINTS,
            {"times": [-1, 5, 6, 9, 10, 11]},
            r"points\[0\].time_from_start=-1e-09 s is negative",
        ),
        (
            JOINTS,
            {"positions": [[0.0, 0.0, 0.0]] * 3 + [[0.0, float("nan"), 0.0]] + [[0.0] * 3] * 2},
            r"points\[3\].positions\[1\]=nan is not finite",
        ),
        (
            JOINTS,
            {"positions": [[0.0] * 3] * 5 + [[0.0, 1.0]]},
            r"points\[5\].positions has 2 values: expected 3",
        ),
        (JOINTS, {"velocities": [[0.0] * 3] * 5 + [[]]}, r"points\[5\].velocities has 0 values"),
        (
            JOINTS,
            {"velocities": [[]] * 5 + [[0.0] * 3]},
            r"points\[5\].velocities has 3 values but points\[0\].velocities is empty",
        ),
        (
            JOINTS,
            {"velocities": [[0.0] * 3] * 5 + [[0.0, 0.2, float("inf")]]},
            r"points\[5\].velocities\[2\]=inf is not finite",
        ),
        (
            JOINTS,
            {"velocities": [[0.0] * 3] * 5 + [[0.0, 0.2, 0.0]]},
            r"points\[5\].velocities\[1\]=0.2: expected 0 \(a trajectory ends at rest",
        ),
        (
            JOINTS,
            {"velocities": [[]] * 6, "accelerations": [[0.0] * 3] * 6},
            r"accelerations without velocities",
        ),
    ],
)
def test_bad_trajectories_are_refused_with_one_line_naming_the_field(names, change, message):
    fields = bad(points("linear"), **change)
    if "times" in change and not change["times"]:
        fields = ([], [], [], [])
    with pytest.raises(ConfigError, match=message) as caught:
        command(fields, names)
    assert "\n" not in str(caught.value)


def test_the_cost_bound_is_named():
    with pytest.raises(
        ConfigError, match=r"points has 6 points: more than max_samples=5, the bound"
    ):
        command(points("linear"), max_points=5)
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 200)
    with pytest.raises(
        ConfigError,
        match=r"samples of sample_period_s=0.01 with the shaper: more than max_samples=200",
    ):
        shaper.shape(command(points("linear")), 0)


def residual(params: TwoMassParams, reference, dt: float, settle_s: float) -> float:
    """Peak |x2 - x1| after ``settle_s`` of a stiff PD on mass 1 tracking ``reference``."""
    plant = TwoMassPlant(params, dt)
    state = plant.initial_state()
    peak = 0.0
    for k, (r, rv) in enumerate(zip(*reference, strict=True)):
        effort = 4000.0 * (r - state[0]) + 300.0 * (rv - state[1])
        state = plant.step(state, effort)
        if k * dt >= settle_s:
            peak = max(peak, abs(state[2] - state[0]))
    return peak


def test_a_multi_joint_trajectory_on_a_two_mass_plant_per_joint_loses_its_residual_vibration():
    plants = {
        joint: TwoMassParams(m2_kg=m2) for joint, m2 in zip(JOINTS, (0.1, 0.2, 0.05), strict=True)
    }
    designs = {
        j: {"type": "zvd", "wn_rad_s": p.second_mode.wn_rad_s, "zeta": p.second_mode.zeta}
        for j, p in plants.items()
    }
    none = {j: {"type": "none"} for j in JOINTS}
    move = ([0, NS, 2 * NS], [[0.0] * 3, [0.5, 1.0, -0.8], [0.5, 1.0, -0.8]], [[]] * 3, [[]] * 3)
    dt = 0.001
    peaks = {}
    for name, design in (("shaped", designs), ("unshaped", none)):
        out = TrajectoryShaper(JOINTS, shapers(design, dt), dt, 100_000).shape(command(move), 0)
        times = out.times_from_start_ns / NS
        knots = Knots(
            times, out.samples.positions, out.samples.velocities, out.samples.accelerations
        )
        executed = sample(knots, np.arange(round(6.0 / dt)) * dt)  # as the controller runs it
        peaks[name] = [
            residual(
                plants[j], (executed.positions[:, c], executed.velocities[:, c]), dt, settle_s=3.0
            )
            for c, j in enumerate(JOINTS)
        ]
        if name == "shaped":  # each joint is shaped as it would be alone
            for c, joint in enumerate(JOINTS):
                alone = TrajectoryShaper(
                    (joint,), shapers({joint: designs[joint]}, dt), dt, 100_000
                )
                single = read_trajectory(
                    (0, ""),
                    (joint,),
                    (move[0], [[row[c]] for row in move[1]], [[]] * 3, [[]] * 3),
                    (joint,),
                    10,
                )
                own = alone.shape(single, 0).samples.positions[:-1, 0]  # the last is set exactly
                np.testing.assert_array_equal(own, out.samples.positions[: len(own), c])
    for shaped, unshaped in zip(peaks["shaped"], peaks["unshaped"], strict=True):
        assert unshaped > 1e-3 and shaped < 0.05 * unshaped, peaks


def test_the_first_trajectory_starts_where_the_joints_are_when_that_is_known():
    shaper = TrajectoryShaper(JOINTS, shapers(), DT, 100_000)
    shaper.set_rest([0.3, -0.2, 0.1])  # e.g. from /joint_states
    fields = ([NS, 2 * NS], [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], [[]] * 2, [[]] * 2)
    shaped = shaper.shape(command(fields), 0)
    assert shaped.samples.positions[0].tolist() == pytest.approx([0.3, -0.2, 0.1], abs=1e-15)
    # linear from there to the first point over its 1 s, as the controller would go
    assert shaped.samples.velocities[1, 2] == pytest.approx(0.9 * shaper.shapers[2].amplitudes[0])
    shaper.set_rest([5.0, 5.0, 5.0])  # after a trajectory the shaper knows where it is
    again = shaper.shape(command(fields), 100 * NS)
    assert again.samples.positions[0].tolist() == pytest.approx([2.0, 2.0, 2.0], abs=1e-15)
