"""Simulator-only disturbances, each measured in the simulator: the friction PyBullet reports,
the true bodies it simulates (while the controller keeps the file's), the joints' lag, and a
fixed latency."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from upright_cli.arrangement import load_arrangement
from upright_cli.cli import main
from upright_cli.disturbances import (COMMAND_RATE, TONE_SPACING, VIBRATION_BAND, BaseVibration, Disturbances, TrackingLag,
                                      draw_body_errors, multisine)
from upright_cli.log import read_run
from upright_cli.robot import shared_robot
from upright_cli.sim import SimOptions, Simulation, World, check_options, run_simulation

ARR = Path(__file__).resolve().parent.parent / "arrangements"


def _friction(sim, name):
    p = sim.world.p
    return p.getDynamicsInfo(sim.world.bodies[name], -1, physicsClientId=sim.world.cid)[1]


@pytest.mark.parametrize("scale", [0.5, 0.2])
def test_mu_scale_scales_every_simulated_pair(tmp_path, scale):
    """The arch: tray-block 0.30 and block-top 0.42; PyBullet multiplies the two bodies'
    coefficients (the tray's is 1)."""
    sims = {s: Simulation(SimOptions(arrangement="arch", duration=0.01, out=str(tmp_path), mu_scale=s))
            for s in (1.0, scale)}
    try:
        for c in sims[scale].arr.contacts:
            pair = math.prod(_friction(sims[scale], n) for n in c.pair if n != "tray")
            assert pair == pytest.approx(scale * c.mu, rel=1e-6)
            assert pair == pytest.approx(scale * math.prod(_friction(sims[1.0], n) for n in c.pair if n != "tray"))
        assert [c.mu for c in sims[scale].mpc.arr.contacts] == [c.mu for c in sims[1.0].arr.contacts]  # the plan's mu
    finally:
        for s in sims.values():
            s.world.close()


def test_mass_and_com_errors_change_the_simulated_body_not_the_model(tmp_path):
    opt = SimOptions(arrangement="cups", duration=0.01, out=str(tmp_path), mass_error=0.3, com_error=0.01, seed=7)
    sim, nominal = Simulation(opt), Simulation(SimOptions(arrangement="cups", duration=0.01, out=str(tmp_path)))
    try:
        p, cid = sim.world.p, sim.world.cid
        factors = sim.body_errors.mass_factor
        assert len(set(factors.values())) == len(factors) and all(0.7 <= f <= 1.3 for f in factors.values())
        for b in sim.arr.bodies:
            info = p.getDynamicsInfo(sim.world.bodies[b.name], -1, physicsClientId=cid)
            ref = nominal.world.p.getDynamicsInfo(nominal.world.bodies[b.name], -1, physicsClientId=nominal.world.cid)
            assert info[0] == pytest.approx(factors[b.name] * b.mass, rel=1e-9)  # simulated mass
            np.testing.assert_allclose(info[2], factors[b.name] * np.array(ref[2]), rtol=1e-9)  # inertia, same shape
            offset = np.array(info[3]) - np.array(ref[3])  # the CoM in the object's frame
            np.testing.assert_allclose(offset, sim.body_errors.com_offset_o[b.name], atol=1e-12)
            assert 0 < np.abs(offset).max() <= 0.01
            # the controller's model is the file's
            assert sim.mpc.arr.body(b.name).mass == b.mass == nominal.arr.body(b.name).mass
            np.testing.assert_array_equal(sim.mpc.arr.body(b.name).com_e, nominal.arr.body(b.name).com_e)
    finally:
        sim.world.close()
        nominal.world.close()


@pytest.mark.parametrize("target", ["top", None])
def test_com_offset_and_inertia_scale_put_the_simulated_body_where_asked(tmp_path, target):
    """The arch with --com-offset 0.01,-0.02,0.03 (on the top block, or on every block) and
    --inertia-scale 0.5: the CoM PyBullet simulates, in each body's own frame, is the nominal one
    moved by exactly that offset (no random part: com_error is 0), the others' stay, the
    principal inertias are half the nominal ones, the masses unchanged — and the controller plans
    with the file's bodies."""
    offset = np.array([0.01, -0.02, 0.03])
    opt = SimOptions(arrangement="arch", duration=0.01, out=str(tmp_path), com_offset=tuple(offset),
                     com_offset_object=target, inertia_scale=0.5)
    sim, nominal = Simulation(opt), Simulation(SimOptions(arrangement="arch", duration=0.01, out=str(tmp_path)))
    try:
        for b in sim.arr.bodies:
            info = sim.world.p.getDynamicsInfo(sim.world.bodies[b.name], -1, physicsClientId=sim.world.cid)
            ref = nominal.world.p.getDynamicsInfo(nominal.world.bodies[b.name], -1, physicsClientId=nominal.world.cid)
            moved = target in (None, b.name)
            np.testing.assert_allclose(np.array(info[3]) - np.array(ref[3]), offset if moved else 0.0, atol=1e-12)
            assert info[0] == ref[0] == b.mass
            np.testing.assert_allclose(info[2], 0.5 * np.array(ref[2]), rtol=1e-12)
        bc = sim.mpc.bc
        np.testing.assert_array_equal(bc.com_e, nominal.mpc.bc.com_e)
        np.testing.assert_array_equal(bc.inertia_e, nominal.mpc.bc.inertia_e)
        drawn = sim.body_errors.as_dict()
        assert drawn["com_offset_m"]["top"] == pytest.approx(offset.tolist())
        assert drawn["inertia_factor"] == {"block1": 0.5, "block2": 0.5, "top": 0.5}
    finally:
        sim.world.close()
        nominal.world.close()


@pytest.mark.parametrize("args,needle", [
    (["--com-offset", "0,0,0.01", "--com-offset-object", "lid"], "option 'com_offset_object': no object 'lid'"),
    (["--com-offset", "0,0.01"], "3 finite numbers within ±1 m"),
    (["--com-offset", "0,0,1.5"], "3 finite numbers within ±1 m"),
    (["--inertia-scale", "0"], "--inertia-scale"),
])
def test_bad_exact_body_options_exit_2(tmp_path, args, needle):
    r = CliRunner().invoke(main, ["sim", "-a", "arch", "-d", "0.01", "--out", str(tmp_path), *args])
    assert r.exit_code == 2 and needle in r.output and "Traceback" not in r.output, r.output
    assert not list(tmp_path.glob("*.mcap"))


def test_pose_error_moves_each_object_with_its_support(tmp_path):
    opt = SimOptions(arrangement="stack3", duration=0.01, out=str(tmp_path), pose_error=0.005, seed=3)
    sim, nominal = Simulation(opt), Simulation(SimOptions(arrangement="stack3", duration=0.01, out=str(tmp_path)))
    try:
        _, C_we = sim.world.tray_pose()
        moved, ref = sim.world.com_positions(), nominal.world.com_positions()
        for b in sim.arr.bodies:
            shift_e = C_we.T @ (moved[b.name] - ref[b.name])
            np.testing.assert_allclose(shift_e[:2], sim.body_errors.pose_offset_e[b.name], atol=1e-9)
            assert abs(shift_e[2]) < 1e-9  # horizontal only
            if b.parent != "tray":  # on top of its support's offset
                own = sim.body_errors.pose_offset_e[b.name] - sim.body_errors.pose_offset_e[b.parent]
                assert np.abs(own).max() <= 0.005
    finally:
        sim.world.close()
        nominal.world.close()


def test_draws_are_seeded_and_independent():
    names, parents = ["a", "b"], {"a": "tray", "b": "a"}
    both = draw_body_errors(Disturbances(mass_error=0.2, com_error=0.01), names, parents, seed=5)
    mass_only = draw_body_errors(Disturbances(mass_error=0.2), names, parents, seed=5)
    assert both.mass_factor == mass_only.mass_factor  # switching the CoM error on changes no mass
    assert draw_body_errors(Disturbances(mass_error=0.2), names, parents, seed=6).mass_factor != both.mass_factor


def test_the_vibration_signal_is_a_unit_rms_circular_multisine_in_its_band():
    """Sampled over one whole period: the acceleration's vector RMS is 1, in every horizontal
    direction 1/√2 (circular tones), its spectrum lies in the band, and w is its integral."""
    vib = BaseVibration(1.0, seed=3, h=0.001)
    h, n = 0.001, round(1 / TONE_SPACING / 0.001)
    a, w = map(np.array, zip(*(multisine(k * h, vib.freqs, vib.phases, vib.senses) for k in range(n))))
    assert math.sqrt(np.mean(np.sum(a**2, axis=1))) == pytest.approx(1.0, rel=1e-9)
    for angle in np.linspace(0, np.pi, 7):
        d = np.array([math.cos(angle), math.sin(angle)])
        assert math.sqrt(np.mean((a @ d) ** 2)) == pytest.approx(1 / math.sqrt(2), rel=1e-9)
    f = np.fft.rfftfreq(n, h)
    power = np.sum(np.abs(np.fft.rfft(a, axis=0)) ** 2, axis=1)
    assert power[(f < VIBRATION_BAND[0] - 1e-6) | (f > VIBRATION_BAND[1] + 1e-6)].sum() < 1e-20 * power.sum()
    eps = 1e-6
    for t in (0.0123, 0.2, 0.377):
        dw = (multisine(t + eps, vib.freqs, vib.phases, vib.senses)[1]
              - multisine(t - eps, vib.freqs, vib.phases, vib.senses)[1]) / (2 * eps)
        np.testing.assert_allclose(dw, multisine(t, vib.freqs, vib.phases, vib.senses)[0], atol=1e-6)  # w' = a
    assert abs(w.mean(axis=0)).max() < 1e-12  # no drift: the base shakes about its path
    other = BaseVibration(1.0, seed=4, h=0.001)
    assert not np.allclose(other.phases, vib.phases)


@pytest.mark.parametrize("arrangement, level", [("bottle", 4.0), ("cups", 2.0)])
def test_vibration_level_is_calibrated(tmp_path, arrangement, level):
    """Measured in PyBullet: the RMS of the tray's high-passed acceleration per unit base speed,
    over a robust run to goal 1, is within 20 % of the requested level (the calibration of
    EE_GAIN and RING_DOWN: 30 runs over 5 arrangement/mode pairs, 2 levels, 3 seeds, gave
    0.85-1.17 of the level when nothing dropped)."""
    s = run_simulation(SimOptions(arrangement=arrangement, mode="robust", goal=(-2.0, 1.0, 0.0), duration=3.0,
                                  vibration=level, seed=1, out=str(tmp_path)))
    m = s.disturbances["measured"]
    assert not s.dropped
    assert m["ee_hp_accel_rms_per_base_speed"] == pytest.approx(level, rel=0.2)
    assert s.disturbances["vibration_mps2"] == level
    calm = run_simulation(SimOptions(arrangement=arrangement, mode="robust", goal=(-2.0, 1.0, 0.0), duration=3.0,
                                     seed=1, out=str(tmp_path)))
    assert calm.disturbances["measured"]["ee_hp_accel_rms_per_base_speed"] < 0.5 * level  # the motion's own share


@pytest.mark.parametrize("tau", [0.02, 0.05])
def test_a_velocity_step_through_the_lag_reaches_63_percent_after_tau(tau):
    """Measured in PyBullet: a wrist joint commanded a 0.5 rad/s step through the lag."""
    robot = shared_robot()
    h = 0.001
    world = World(load_arrangement(ARR / "bottle.yaml"),
                  robot.urdf_path, robot.home, robot.joint_names)
    try:
        lag = TrackingLag(tau, h, robot.home)
        step = np.zeros(9)
        step[8] = 0.5
        v_meas = []
        for k in range(int(4 * tau / h)):
            v_ref, q_ref = lag.step(k, step)
            world.command(v_ref, q_ref)
            world.step()
            v_meas.append(world.joint_state()[1][8])
        t63 = (np.argmax(np.array(v_meas) >= 0.632 * 0.5) + 1) * h
        assert t63 == pytest.approx(tau, abs=0.01)  # within one control period
        assert v_meas[-1] == pytest.approx(0.5 * (1 - math.exp(-4)), abs=0.02)
    finally:
        world.close()


def test_the_lag_holds_commands_at_125_hz():
    lag = TrackingLag(0.0, 0.001, np.zeros(9))
    every = round(1 / (COMMAND_RATE * 0.001))
    seen = [lag.step(k, np.full(9, float(k)))[0][0] for k in range(3 * every)]
    assert seen == [float(every * (k // every)) for k in range(3 * every)]


def test_a_fixed_latency_delays_the_plan(tmp_path):
    s = run_simulation(SimOptions(duration=0.2, out=str(tmp_path), latency=0.05, name="late"))
    run = read_run(s.log)
    stats = run.frame("/mpc/stats")
    np.testing.assert_allclose(stats["applied_at"] - stats["t"], 0.05, atol=1e-12)
    cmd = run.frame("/robot/command")
    moving = cmd[(cmd[[f"u_{i}" for i in range(9)]].abs().max(axis=1) > 0)]
    assert moving["t"].min() == pytest.approx(0.05, abs=1e-9)  # nothing moves before the first plan arrives
    assert run.config["disturbances"]["mu_scale"] == 1.0 and run.config["options"]["latency"] == 0.05


def test_cli_runs_full_and_robust_with_a_mu_scale(tmp_path):
    for mode in ("full", "robust"):
        r = CliRunner().invoke(main, ["sim", "--arrangement", "bottle", "--constraints", mode, "--mu-scale", "0.5",
                                      "--goal", "-2,1,0", "--json", "-d", "1.0", "--out", str(tmp_path)])
        assert r.exit_code == 0, r.output
        d = json.loads(r.output[r.output.index("{"):])
        assert d["disturbances"]["mu_scale"] == 0.5 and d["disturbances"]["mass_error"] == 0.0
        assert read_run(d["log"], topics=()).summary["disturbances"]["mu_scale"] == 0.5


@pytest.mark.parametrize("field,value", [("mu_scale", 0.0), ("mu_scale", math.nan), ("mass_error", 1.0),
                                         ("com_error", -0.01), ("pose_error", 0.5), ("vibration", math.inf),
                                         ("tracking_lag", -1.0), ("latency", 2.0), ("latency", "late")])
def test_disturbance_bounds(field, value):
    from upright_cli.errors import UprightError

    with pytest.raises(UprightError, match=f"option '{field}'"):
        check_options(SimOptions(**{field: value}))


def test_a_placement_that_starts_objects_inside_each_other_is_warned_about():
    """Two cups (r = 25 mm) drawn 9.2 mm into each other are reported with that depth, computed
    as circles; boxes by their polyhedra; objects moved together, or apart, are not."""
    from upright_cli.arrangement import load_arrangement, resolve_arrangement
    from upright_cli.disturbances import BodyErrors
    from upright_cli.sim.bodies import placement_overlaps

    cups = load_arrangement(resolve_arrangement("cups"))
    a, b = cups.bodies[0], cups.bodies[1]
    gap = np.linalg.norm((a.r_oe_e - b.r_oe_e)[:2]) - 0.05  # the file's clearance between the two rims
    toward = (b.r_oe_e - a.r_oe_e)[:2] / np.linalg.norm((b.r_oe_e - a.r_oe_e)[:2])

    def errors(shift_b):
        names = [x.name for x in cups.bodies]
        return BodyErrors({n: 1.0 for n in names}, {n: np.zeros(3) for n in names},
                          {n: (np.asarray(shift_b) if n == b.name else np.zeros(2)) for n in names},
                          {n: 1.0 for n in names})

    (w,) = placement_overlaps(cups, errors(-(gap + 0.0092) * toward))
    assert f"'{a.name}' and '{b.name}' start 9.2 mm inside each other" in w
    assert placement_overlaps(cups, errors(+0.01 * toward)) == []
    assert placement_overlaps(cups, errors(-(gap - 0.001) * toward)) == []  # 1 mm short of touching
    arch = load_arrangement(resolve_arrangement("arch"))
    names = [x.name for x in arch.bodies]
    same = BodyErrors({n: 1.0 for n in names}, {n: np.zeros(3) for n in names},
                      {n: np.array([0.03, -0.02]) for n in names}, {n: 1.0 for n in names})
    assert placement_overlaps(arch, same) == []  # the whole arch moved as one
    from upright_cli import geometry

    b1, b2 = arch.body("block1"), arch.body("block2")
    apart, _ = geometry.separation(b1.poly, b2.poly)  # the file's gap between the two supports
    unit = (b1.r_oe_e - b2.r_oe_e)[:2] / np.linalg.norm((b1.r_oe_e - b2.r_oe_e)[:2])
    pushed = dataclasses.replace(same, pose_offset_e={**same.pose_offset_e,
                                                      "block2": same.pose_offset_e["block2"] + (apart + 0.005) * unit})
    assert any("'block1' and 'block2'" in w for w in placement_overlaps(arch, pushed))
