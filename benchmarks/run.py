"""Timings of the toolkit, side by side with a bare Pinocchio floor and the Robotics Toolbox.

Run: python benchmarks/run.py [--repeats N] [--no-rtb]

Every figure is the median of N repeats after one warm-up, all in this one process, so the
ratios (real-time factor, overhead against the floor, speed-up over the toolbox) compare
runs on the same machine at the same time. No numbers here are asserted by the tests.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import scara  # noqa: E402
from scara import clik  # noqa: E402
from scara import kinematics as kin  # noqa: E402
from scara.control import AdaptiveController, OperationalSpaceController, RobustController  # noqa: E402
from scara.simulation import simulate  # noqa: E402
from scara.study import run_study  # noqa: E402

SEED_PATH = ROOT / "scenarios" / "seed_path.toml"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def median_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def floor_loop(robot: scara.Robot, plant: scara.Robot, calls: str, n: int) -> float:
    """One pass of n steps of the Pinocchio calls a step needs, in a bare loop (seconds)."""
    m, d, pm, pd, fid = (
        robot.model,
        robot.model.createData(),
        plant.model,
        plant.model.createData(),
        robot.ee_frame_id,
    )
    q = np.array([0.3, 1.0, 0.7, 0.2])
    v = np.full(4, 0.1)
    a = np.full(4, 0.2)
    e = [np.ascontiguousarray(x) for x in np.eye(4)]
    placement, plant_placement = d.oMf[fid], pd.oMf[fid]
    t0 = time.perf_counter()
    for _ in range(n):
        if "J" in calls:  # the Jacobian, and the end-effector placement it computes
            pin.computeFrameJacobian(m, d, q, fid, LWA)
            placement.homogeneous
        if "D" in calls:
            pin.computeJointJacobiansTimeVariation(m, d, q, v)
            pin.getFrameJacobianTimeVariation(m, d, fid, LWA)
        if "G" in calls:  # two partial derivatives of J (the manipulability gradient)
            for i in (0, 1):
                pin.computeJointJacobiansTimeVariation(m, d, q, e[i])
                pin.getFrameJacobianTimeVariation(m, d, fid, LWA)
        if "R" in calls:
            pin.rnea(m, d, q, v, a)
        if "Y" in calls:
            for _k in range(3):
                pin.computeJointTorqueRegressor(m, d, q, v, a)
        if "P" in calls:  # RK4 plant step and the logged pose
            for _k in range(4):
                pin.aba(pm, pd, q, v, a)
            pin.forwardKinematics(pm, pd, q)
            pin.updateFramePlacement(pm, pd, fid)
            plant_placement.homogeneous
    return time.perf_counter() - t0


def rtb_model(robot: scara.Robot):
    """The same arm as a Robotics Toolbox DH model (standard DH, the seed's table)."""
    import roboticstoolbox as rtb

    geo = kin.geometry(robot)
    m = robot.model
    Rx = np.diag([1.0, -1.0, -1.0])  # rotation by pi about x (alpha2)
    links = []
    for j, (kind, a, alpha, d) in enumerate(
        [
            ("R", geo.a1, 0.0, geo.d0),
            ("R", geo.a2, np.pi, 0.0),
            ("P", 0.0, 0.0, 0.0),
            ("R", 0.0, 0.0, 0.0),
        ]
    ):
        I = m.inertias[j + 1]
        r, Ic = np.array(I.lever), np.array(I.inertia)
        if j == 0:
            r = r - [geo.a1, 0, 0]
        if j == 1:
            r, Ic = Rx.T @ (r - [geo.a2, 0, 0]), Rx.T @ Ic @ Rx
        kw = dict(
            a=a,
            alpha=alpha,
            m=I.mass,
            r=r,
            I=Ic,
            Jm=robot.rotor_inertia[j],
            G=robot.gear_ratio[j],
            B=robot.motor_friction[j],
        )
        links.append(rtb.RevoluteDH(d=d, **kw) if kind == "R" else rtb.PrismaticDH(theta=0.0, **kw))
    return rtb.DHRobot(links, name="scara")


def rtb_loop(arm, ref: clik.ClikResult, n: int, dt: float) -> float:
    """Computed-torque control with the toolbox's rne and accel, RK4 plant: seconds for n steps."""
    kp, kd = 50.0, 150.0
    q, dq = ref.q[0].copy(), ref.dq[0].copy()
    h = dt
    t0 = time.perf_counter()
    for k in range(n):
        y = ref.ddq[k] + kd * (ref.dq[k] - dq) + kp * (ref.q[k] - q)
        tau = arm.rne(q, dq, y)
        a1 = arm.accel(q, dq, tau)
        a2 = arm.accel(q + h / 2 * dq, dq + h / 2 * a1, tau)
        a3 = arm.accel(q + h / 2 * (dq + h / 2 * a1), dq + h / 2 * a2, tau)
        a4 = arm.accel(q + h * (dq + h / 2 * a2), dq + h * a3, tau)
        q = q + h * dq + h * h / 6 * (a1 + a2 + a3)
        dq = dq + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-rtb", action="store_true", help="skip the Robotics Toolbox comparison")
    args = ap.parse_args()
    R = args.repeats
    model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
    traj = scara.trajectory.load(SEED_PATH)
    dt, T = 1e-3, traj.duration
    n = int(round(T / dt)) + 1
    rows: list[tuple[str, float, float | None]] = []

    grid = np.arange(n) * dt
    rows.append(
        ("sample seed trajectory at 1 kHz", median_time(lambda: traj.sample(grid), R), None)
    )
    floors = {"inverse": "J", "transpose": "J", "pseudoinverse": "JG", "second_order": "JD"}
    for scheme in clik.SCHEMES:
        t = median_time(lambda s=scheme: clik.solve(model, traj, s, dt=dt), R)
        rows.append(
            (
                f"CLIK {scheme}",
                t,
                statistics.median(floor_loop(model, plant, floors[scheme], n) for _ in range(3)),
            )
        )
    ref = clik.solve(model, traj, "second_order", dt=dt)
    runs = [
        (f"robust eps={e:g}", lambda e=e: RobustController(model, eps=e), ref, "RP")
        for e in (0.005, 0.001, 0.01)
    ]
    runs += [("adaptive", lambda: AdaptiveController(model), ref, "YP")]
    runs += [
        (
            f"operational space ki={ki:g}",
            lambda ki=ki: OperationalSpaceController(model, ki=ki),
            traj,
            "JDRP",
        )
        for ki in (1000.0, 0.0)
    ]
    for name, make, reference, calls in runs:
        t = median_time(
            lambda mk=make, r=reference: simulate(plant, mk(), r, dt=dt, progress=False), R
        )
        rows.append(
            (name, t, statistics.median(floor_loop(model, plant, calls, n) for _ in range(3)))
        )
    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(1000))
        t = median_time(
            lambda: run_study(out=Path(tmp) / f"s{next(counter)}", figures=False, progress=False),
            max(1, R // 2),
        )
    rows.append(("scara study --no-figures (all of it)", t, None))

    print(f"\nseed path {T:g} s at {1 / dt:g} Hz; median of {R} repeats after a warm-up\n")
    print(f"{'run':40s} {'wall [s]':>9s} {'x real time':>12s} {'floor [s]':>10s} {'overhead':>9s}")
    for name, t, floor in rows:
        rtf = T / t
        extra = f"{floor:10.3f} {t / floor:9.2f}" if floor else f"{'':10s} {'':9s}"
        print(f"{name:40s} {t:9.3f} {rtf:12.1f} {extra}")

    # scaling with simulated duration and control rate (robust, eps = 0.005)
    print("\nscaling (robust, eps = 0.005):")
    for dur in (10.0, 20.0, 40.0):
        t = median_time(
            lambda d=dur: simulate(
                plant, RobustController(model), ref, dt=dt, duration=d, progress=False
            ),
            3,
        )
        print(
            f"  duration {dur:5.1f} s at 1 kHz: {t:7.3f} s  ({t / dur * 1e3:.2f} ms per simulated s)"
        )
    for rate in (500.0, 1000.0, 2000.0):
        r_ref = clik.solve(model, traj, "second_order", dt=1.0 / rate, duration=10.0)
        t = median_time(
            lambda rr=r_ref, h=1.0 / rate: simulate(
                plant, RobustController(model), rr, dt=h, duration=10.0, progress=False
            ),
            3,
        )
        print(
            f"  rate {rate:6.0f} Hz over 10 s: {t:7.3f} s  ({t / (10.0 * rate) * 1e6:.2f} us per step)"
        )
    tracemalloc.start()
    simulate(plant, RobustController(model), ref, dt=dt, duration=10.0, progress=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(
        f"  memory: peak {peak / 1e6:.1f} MB for 10 s at 1 kHz = {peak / 10.0 / 1e6:.2f} MB per simulated s"
    )

    if args.no_rtb:
        return
    try:
        arm = rtb_model(model)
    except ImportError:
        print("\nRobotics Toolbox not installed: pip install -e '.[bench]' for the comparison")
        return
    q, dq, ddq = ref.q[1000], ref.dq[1000], ref.ddq[1000]
    tau_ours = scara.dynamics.inverse_dynamics(model, q, dq, ddq)
    tau_rtb = arm.rne(q, dq, ddq)  # the toolbox adds k_r^2 I_m ddq and k_r^2 f_m dq too
    print(
        "\nmodel check at t = 1 s: max |tau_ours - tau_toolbox| = "
        f"{np.abs(tau_ours - tau_rtb).max():.2e} N m "
        f"(torques {np.round(tau_ours, 3).tolist()})"
    )
    m_steps = 2000  # the toolbox is slow: time 2 s of the loop and compare per step
    t_rtb = statistics.median(rtb_loop(arm, ref, m_steps, dt) for _ in range(3))
    ct = RobustController(model, rho=0.0)  # computed torque: the same control law
    t_ours = median_time(
        lambda: simulate(plant, ct, ref, dt=dt, duration=(m_steps - 1) * dt, progress=False), R
    )
    print(
        f"computed-torque loop, {m_steps} steps: toolbox {t_rtb / m_steps * 1e6:.1f} us/step, "
        f"ours {t_ours / m_steps * 1e6:.1f} us/step: speed-up {t_rtb / t_ours:.1f}x"
    )


if __name__ == "__main__":
    main()
