"""Timings of the toolkit, side by side with a bare Pinocchio floor and the Robotics Toolbox.

Run: python benchmarks/run.py [--repeats N] [--no-rtb] [--campaign-samples N | --no-campaign]
     python benchmarks/run.py --only-campaign      (the campaign's throughput alone)
     python benchmarks/run.py --only-campaign --campaign-before TREE  (and against an older tree)

Every figure is the median of N repeats after one warm-up, all in this one process, so the
ratios (real-time factor, overhead against the floor, speed-up over the toolbox) compare
runs on the same machine at the same time. Each repeat times every run once and, back to
back with it, its floor, so that a slow spell of a shared machine falls on a run and its
floor alike. No numbers here are asserted by the tests.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from tqdm import tqdm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import cpp_loop  # noqa: E402  (benchmarks/cpp_loop.py)
from scara.control import (  # noqa: E402
    AdaptiveController,
    ComputedTorqueController,
    Controller,
    OperationalSpaceController,
    PDGravityController,
    RobustController,
)
from scara.plant import PlantOptions  # noqa: E402
from scara.sensors import SensorOptions  # noqa: E402
from scara.simulation import simulate  # noqa: E402
from scara.study import run_study  # noqa: E402

import scara  # noqa: E402
from scara import clik  # noqa: E402
from scara import kinematics as kin  # noqa: E402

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


#: The Pinocchio calls one step makes, by run kind (see floor_loop): CLIK schemes use J
#: (Jacobian and the placement it computes), D (joint Jacobians and their time variation,
#: then the frame's J and dJ/dt) and G (dJ/dq_1, dJ/dq_2 for the manipulability gradient);
#: controllers R (RNEA), Y (two joint torque regressors), g (generalized gravity), D; the
#: plant P (four ABA for RK4,
#: in the WORLD convention, which leaves the joint placements for the logged pose).
FLOOR_CALLS = {
    "J": ["jac(m, d, q, fid, LWA)", "placement.homogeneous"],
    "D": ["jac_dot(m, d, q, v)", "frame_jac(m, d, fid, LWA)", "placement.homogeneous"]
    + ["jac_var(m, d, fid, LWA)"],
    "G": ["jac_dot(m, d, q, e0)", "jac_var(m, d, fid, LWA)"]
    + ["jac_dot(m, d, q, e1)", "jac_var(m, d, fid, LWA)"],
    "R": ["rnea(m, d, q, v, a)"],
    "g": ["gravity(m, d, q)"],
    "Y": ["regressor(m, d, q, v, a)", "regressor(m, d, q, v, zero)"],
    "P": ["aba(pm, pd, q, v, a, WORLD)"] * 4
    + ["place(pm, pd, fid)", "plant_placement.homogeneous"],
}


def floor_loop(robot: scara.Robot, plant: scara.Robot, calls: str, n: int) -> float:
    """Seconds for n steps of the Pinocchio calls a step needs (FLOOR_CALLS), in a bare loop.

    The loop is generated as source, one line per call with nothing around them, so the
    floor carries no Python structure beyond the calls themselves.
    """
    m, pm = robot.model, plant.model
    d, pd = m.createData(), pm.createData()
    fid = robot.ee_frame_id
    env = dict(
        m=m, d=d, pm=pm, pd=pd, fid=fid, LWA=LWA, WORLD=pin.Convention.WORLD,
        q=np.array([0.3, 1.0, 0.7, 0.2]), v=np.full(4, 0.1), a=np.full(4, 0.2), zero=np.zeros(4),
        e0=np.array([1.0, 0, 0, 0]), e1=np.array([0, 1.0, 0, 0]),
        placement=d.oMf[fid], plant_placement=pd.oMf[fid],
        jac=pin.computeFrameJacobian, jac_dot=pin.computeJointJacobiansTimeVariation,
        jac_var=pin.getFrameJacobianTimeVariation, frame_jac=pin.getFrameJacobian,
        rnea=pin.rnea, aba=pin.aba, gravity=pin.computeGeneralizedGravity,
        regressor=pin.computeJointTorqueRegressor,
        place=pin.updateFramePlacement,
    )  # fmt: skip
    body = "".join(f"        {line}\n" for key in calls for line in FLOOR_CALLS[key])
    exec(f"def loop(n):\n    for _ in range(n):\n{body}", env)
    t0 = time.perf_counter()
    env["loop"](n)  # type: ignore[operator]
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


def readme_plugin() -> type:
    """The plug-in controller of the README's "Adding a controller" (its first Python block,
    ``my_controllers.py``), imported from a temporary copy."""
    import importlib.util
    import re

    section = (ROOT / "README.md").read_text().split("## Adding a controller", 1)[1]
    code = re.search(r"```python\n(# my_controllers.py\n.*?)```", section, flags=re.S)
    if code is None:
        raise SystemExit("README.md: no my_controllers.py block under 'Adding a controller'")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "my_controllers.py"
        path.write_text(code.group(1))
        spec = importlib.util.spec_from_file_location("my_controllers", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module.JointPD


def check_same_positions(name: str, ours, Q_cpp: np.ndarray, tol: float = 1e-12) -> None:
    """The C++ loop must log the positions our run logs (the same law, plant and order of
    operations): a difference above ``tol`` [rad or m] means the two loops are not the same
    loop, and the ratio between them would mean nothing."""
    d = float(np.abs(ours.q[: len(Q_cpp)] - Q_cpp).max())
    if not d <= tol:
        raise SystemExit(f"{name}: the C++ loop's positions differ from ours by {d:.3e} > {tol:g}")
    print(f"{name}: the C++ loop logs our positions (largest difference {d:.1e})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-rtb", action="store_true", help="skip the Robotics Toolbox comparison")
    ap.add_argument("--campaign-samples", type=int, default=25,
                    help="samples of the campaign throughput (each: every seed run)")  # fmt: skip
    ap.add_argument("--campaign-rounds", type=int, default=3, help="rounds of the campaign timing")
    ap.add_argument("--no-campaign", action="store_true", help="skip the campaign throughput")
    ap.add_argument("--only-campaign", action="store_true", help="only the campaign throughput")
    ap.add_argument("--campaign-before", metavar="TREE", type=Path,
                    help="with --only-campaign: the direct way's runs per second against those "
                         "of an older source tree (e.g. a git worktree of an older commit), "
                         "in turn, instead of the four ways")  # fmt: skip
    args = ap.parse_args()
    if args.only_campaign and args.campaign_before:
        from campaign_before import campaign_against  # benchmarks/campaign_before.py

        campaign_against(args.campaign_before, args.campaign_samples, args.campaign_rounds,
                         direct=DIRECT, root=ROOT)  # fmt: skip
        return
    if args.only_campaign:
        campaign_benchmark(args.campaign_samples, args.campaign_rounds)
        return
    R = args.repeats
    model, plant = scara.load_robot(), scara.load_robot(payload=3.0)
    traj = scara.trajectory.load(SEED_PATH)
    dt, T = 1e-3, traj.duration
    n = int(round(T / dt)) + 1
    grid = np.arange(n) * dt
    ref = clik.solve(model, traj, "second_order", dt=dt)
    # (name, run, floor calls or None): each repeat times every run and, back to back, its
    # floor, so a slow spell of this shared machine hits a run and its floor alike
    cases: list[tuple[str, Callable[[], object], str | None]] = [
        ("sample seed trajectory at 1 kHz", lambda: traj.sample(grid), None)
    ]
    floors = {"inverse": "J", "transpose": "J", "pseudoinverse": "JG", "second_order": "D"}
    for scheme in clik.SCHEMES:
        cases.append(
            (f"CLIK {scheme}", lambda s=scheme: clik.solve(model, traj, s, dt=dt), floors[scheme])
        )
    controllers: list[tuple[str, Callable[[], Controller], object, str]] = [
        (f"robust eps={e:g}", lambda e=e: RobustController(model, eps=e), ref, "RP")
        for e in (0.005, 0.001, 0.01)
    ]
    controllers.append(
        ("adaptive", lambda: AdaptiveController(model, lam=1.0, kd=1250.0), ref, "YP")
    )
    for ki in (1000.0, 0.0):
        make = lambda ki=ki: OperationalSpaceController(model, ki=ki)  # noqa: E731
        controllers.append((f"operational space ki={ki:g}", make, traj, "DRP"))
    controllers.append(("computed torque", lambda: ComputedTorqueController(model), ref, "RP"))
    pd_gains = {"kp": [1000.0, 500.0, 2000.0, 100.0], "kd": [200.0, 100.0, 250.0, 20.0]}
    controllers.append(("pd gravity", lambda: PDGravityController(model, **pd_gains), ref, "gP"))
    # a controller of the user's in plain Python: the README's plug-in, one call of its
    # torque per step through the compiled plant step
    JointPD = readme_plugin()
    controllers.append(("python plug-in (README's JointPD)",
                        lambda: JointPD(model, kp=1500.0, kd=250.0), ref, "gP"))  # fmt: skip
    # the same loop in C++ (benchmarks/cpp_loop.cpp) for the laws it has, timed back to back
    cpp: dict[str, Callable[[], float]] = {}
    for name, make, reference, calls in controllers:
        run = lambda mk=make, r=reference: simulate(plant, mk(), r, dt=dt, progress=False)  # noqa: E731
        cases.append((name, run, calls))
        probe = make()
        if probe.name in cpp_loop.LAWS:
            probe.prepare(reference, grid)
            cpp[name] = lambda c=probe: cpp_loop.run(plant, model, c, n, dt)[0]
            check_same_positions(name, run(), cpp_loop.run(plant, model, probe, n, dt)[1])
    # the realistic plant and sensors of the demanding scenario, on the seed path: the cost
    # of the options per step against the same run without them (robust eps=0.005 above)
    realistic = {
        "plant_options": PlantOptions(hard_stops=True, torque_rate_limit=1e5),
        "sensors": SensorOptions(counts=4096, noise_std=5e-6, velocity_cutoff=100.0, delay=1),
    }
    cases.append((
        "robust eps=0.005, plant + sensors on",
        lambda: simulate(plant, RobustController(model), ref, dt=dt, progress=False, **realistic),
        "RP",
    ))  # fmt: skip

    times: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    ratios: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    floor_times: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    cpp_times: dict[str, list[float]] = {name: [] for name in cpp}
    cpp_ratios: dict[str, list[float]] = {name: [] for name in cpp}
    for _, fn, _ in cases:
        fn()  # warm-up
    for fn in cpp.values():
        fn()
    for _ in tqdm(range(R), desc="repeats", leave=False, disable=not sys.stderr.isatty()):
        for name, fn, calls in cases:
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
            if calls:
                floor_times[name].append(floor_loop(model, plant, calls, n))
                ratios[name].append(times[name][-1] / floor_times[name][-1])
            if name in cpp:
                cpp_times[name].append(cpp[name]())
                cpp_ratios[name].append(times[name][-1] / cpp_times[name][-1])
    with tempfile.TemporaryDirectory() as tmp:
        counter = iter(range(1000))
        t_study = median_time(
            lambda: run_study(out=Path(tmp) / f"s{next(counter)}", figures=False, progress=False),
            max(1, R // 2),
        )

    med = statistics.median
    print(f"\nseed path {T:g} s at {1 / dt:g} Hz; medians of {R} repeats after a warm-up")
    print(
        "(overhead: median over the repeats of run time / floor time, each pair timed together)\n"
    )
    print("(vs C++: median of run time / time of the same loop in C++, benchmarks/cpp_loop.cpp)\n")
    head = f"{'run':36s} {'wall [s]':>9s} {'range [s]':>13s} {'us/step':>8s} {'x real time':>11s}"
    print(f"{head} {'floor [s]':>9s} {'overhead':>8s} {'C++ [s]':>8s} {'vs C++':>7s}")
    for name, _, calls in cases:
        ts = times[name]
        line = (f"{name:36s} {med(ts):9.3f} {min(ts):6.3f}-{max(ts):6.3f} "
                f"{med(ts) / n * 1e6:8.2f} {T / med(ts):11.1f}")  # fmt: skip
        if calls:
            line += f" {med(floor_times[name]):9.3f} {med(ratios[name]):8.2f}"
        if name in cpp:
            line += f" {med(cpp_times[name]):8.3f} {med(cpp_ratios[name]):7.2f}"
        print(line)
    name = "scara study --no-figures (all of it)"
    print(f"{name:36s} {t_study:9.3f} {'':13s} {T / t_study:11.1f}  (60 s path / wall time)")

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

    if not args.no_campaign:
        campaign_benchmark(args.campaign_samples, args.campaign_rounds)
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
    ct = ComputedTorqueController(model)  # the toolbox loop's law: inverse dynamics with PD
    t_ours = median_time(
        lambda: simulate(plant, ct, ref, dt=dt, duration=(m_steps - 1) * dt, progress=False), R
    )
    print(
        f"computed-torque loop, {m_steps} steps: toolbox {t_rtb / m_steps * 1e6:.1f} us/step, "
        f"ours {t_ours / m_steps * 1e6:.1f} us/step: speed-up {t_rtb / t_ours:.1f}x"
    )


CAMPAIGN = ROOT / "scenarios" / "campaign.toml"
DIRECT = """
import pickle, sys
from pathlib import Path
from scara.campaign.runner import _write_references, load_campaign, tasks
cfg = load_campaign(sys.argv[1], samples=int(sys.argv[2]))
out = Path(sys.argv[3])
part, parts = (int(a) for a in sys.argv[4:6]) if len(sys.argv) > 4 else (0, 1)
if parts > 1:  # one of the plain processes side by side: its own core, every parts-th run
    import os
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1 - part]})
_write_references(cfg, out / "clik")
rows = [task.evaluate()[0] for task in tasks(cfg, out / "clik")[part::parts]]
(out / "rows.pkl").write_bytes(pickle.dumps(rows))
"""
THROUGH = """
import sys
from scara.campaign.runner import load_campaign, run_campaign
if __name__ == "__main__":  # not in the workers, which import this file as __mp_main__
    cfg = load_campaign(sys.argv[1], samples=int(sys.argv[2]))
    run_campaign(cfg, sys.argv[3], workers=int(sys.argv[4]), report=False)
"""


def campaign_benchmark(samples: int, rounds: int = 3) -> None:
    """The campaign's machinery against the runs themselves, and its scaling with workers.

    The same ``samples`` samples of every run of scenarios/campaign.toml (the seed study's
    runs on sampled plants), each way in a fresh Python process timed from outside (so each
    pays its imports, its compiled laws' loading and the CLIK references once):

    * direct: one process computes the references and calls every (sample, run) in turn
      (the run and its metrics, SampleTask.evaluate), keeping the rows in memory;
    * ``run_campaign`` on a LocalCluster of 1, then of 2 workers: the cluster's start and
      stop, the tasks' trips, the batch files, the table, the summary and the worst runs'
      files (the figures and the report are left out: they do not grow with the runs);
    * pair: two direct processes side by side, each on a core of its own with every other
      run, no Dask at all: what two processes give on this machine, its two cores slowing
      each other down included, the reference for two workers.

    ``rounds`` rounds of the four, back to back, in turn forwards and backwards, so that a
    slow spell of this shared machine falls on all of them and none always comes first; the
    ratios are the medians of each round's ratios. The tables are checked equal to the
    direct rows.
    """
    import pickle
    import subprocess

    from scara.campaign.runner import load_campaign, read_table

    cfg = load_campaign(CAMPAIGN, samples=samples)
    n_runs = samples * len(cfg.runs)
    wall: dict[object, list[float]] = {"direct": [], 1: [], 2: [], "pair": []}
    for r in tqdm(range(rounds), desc="campaign rounds", leave=False,
                  disable=not sys.stderr.isatty()):  # fmt: skip
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            (root / "direct.py").write_text(DIRECT)
            (root / "through.py").write_text(THROUGH)
            for way in list(wall) if r % 2 == 0 else list(wall)[::-1]:
                out = root / str(way)
                common = [str(CAMPAIGN), str(samples)]
                if way in (1, 2):
                    cmds = [[sys.executable, str(root / "through.py"), *common, str(out), str(way)]]
                else:
                    parts = 2 if way == "pair" else 1
                    cmds = [[sys.executable, str(root / "direct.py"), *common,
                             str(out / str(k)), str(k), str(parts)] for k in range(parts)]  # fmt: skip
                    for k in range(parts):
                        (out / str(k)).mkdir(parents=True)
                t0 = time.perf_counter()
                procs = [subprocess.Popen(c, stderr=subprocess.DEVNULL) for c in cmds]
                if any(p.wait() for p in procs):
                    raise SystemExit(f"the {way} way failed")
                wall[way].append(time.perf_counter() - t0)
            direct = pickle.loads((root / "direct" / "0" / "rows.pkl").read_bytes())
            pair = [
                pickle.loads((root / "pair" / str(k) / "rows.pkl").read_bytes()) for k in (0, 1)
            ]
            together = [row for two in itertools.zip_longest(*pair) for row in two if row]
            assert together == direct, "pair"
            for way in (1, 2):
                assert read_table(root / str(way) / "runs.parquet") == direct, way
    med = statistics.median
    overhead = med(a / b - 1 for a, b in zip(wall[1], wall["direct"]))
    speedup = med(a / b for a, b in zip(wall[1], wall[2]))
    pair_speedup = med(a / b for a, b in zip(wall["direct"], wall["pair"]))
    t = {k: med(v) for k, v in wall.items()}
    print(f"\ncampaign: {samples} samples x {len(cfg.runs)} seed runs = {n_runs} runs of 60 s, "
          f"each way a fresh process; medians of {rounds} rounds")  # fmt: skip
    for way, label in (("direct", "direct, one process"), (1, "campaign, 1 worker"),
                       (2, "campaign, 2 workers"),
                       ("pair", "two direct processes")):  # fmt: skip
        ts = wall[way]
        print(f"  {label:22s} {t[way]:7.1f} s  (range {min(ts):.1f}-{max(ts):.1f} s; "
              f"{n_runs / t[way]:.2f} runs/s)")  # fmt: skip
    print(f"  overhead of the campaign on 1 worker: {100 * overhead:+.1f} % of the direct time")
    print(f"  2 workers: {speedup:.2f}x the runs per second of 1 worker")
    print(f"  for reference, two direct processes side by side, half the runs each: "
          f"{pair_speedup:.2f}x the runs per second of one")  # fmt: skip
    big = 10_000 * len(cfg.runs)
    eff = speedup / 2.0
    hours = big * t[1] / n_runs / 3600.0
    print(f"  extrapolated: 10,000 samples x {len(cfg.runs)} runs = {big:,} runs take "
          f"{hours:.1f} h on one worker; on a 64-core cluster of this machine's cores at the "
          f"measured 2-worker efficiency ({eff:.0%}) about {60 * hours / (64 * eff):.0f} min")  # fmt: skip


if __name__ == "__main__":
    main()
