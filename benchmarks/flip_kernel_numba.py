"""A lever of issue 19, measured: the flip's sub-step loop as scalar code compiled with numba.

Run (numba is not a tetherperch dependency; install it into the venv first):

    .venv/bin/pip install numba==0.68.1
    .venv/bin/python benchmarks/flip_kernel_numba.py [--json]

The loop below is ``flip.dynamics.step``'s sub-steps written per env (velocity Verlet, the
rope's RATTLE projection, the rate-limited roll lag), the same IEEE operations in the same
order. The script checks that it gives ``dynamics.step``'s bits on 2000 random states over
30 control steps (armed and disarmed, taut and slack), then times ``dynamics.step`` (the
reference, numpy) against the compiled loop and against the same loop run as plain Python,
at 1, 16, 256 and 4096 envs, in one run; the compile time of the first call is reported
apart. BENCHMARKS.md keeps the results and why the lever is not adopted yet.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace

import numpy as np

from tetherperch.config import load_scenario
from tetherperch.flip.dynamics import FlipParams, body_axes, make_state, next_setpoint, step

_INV_2PI = 0.5 / math.pi
_TWO_PI = 2.0 * math.pi


def _max(a: float, b: float) -> float:
    """np.maximum on two doubles: NaN if either is NaN."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


def _min(a: float, b: float) -> float:
    """np.minimum on two doubles: NaN if either is NaN."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


def _tangent(ay, az, theta, r, r2_floor, r2):
    """Tangent point of the rope from A = (ay, az): (theta unwrapped near the old one, |A|^2,
    the straight length l, the tangent angle psi = theta + acos(r / |A|))."""
    d2 = ay * ay
    d2 += az * az
    d2 = _max(d2, r2_floor)
    line = math.sqrt(d2 - r2)
    raw = math.atan2(az, ay)
    theta = theta - raw
    theta *= _INV_2PI
    theta = np.rint(theta)
    theta *= _TWO_PI
    theta += raw
    psi = math.atan2(line, r)
    psi += theta
    return theta, d2, line, psi


def _rope(ay, az, theta, r, r2_floor, r2):
    """g = l - r psi and its gradient (l A - r (-A_z, A_y)) / |A|^2 at A, theta updated."""
    theta, d2, line, psi = _tangent(ay, az, theta, r, r2_floor, r2)
    gy = line * ay
    gy += az * r
    gy /= d2
    gz = line * az
    gz -= ay * r
    gz /= d2
    g = line - psi * r
    return theta, g, psi, gy, gz


def _substeps_py(
    pos, vel, roll, cos_roll, sin_roll, theta, budget, thrust_acc, setpoint, disarmed,
    c_sub, c_dt, c_off, c_r, c_gain, c_max_droll, c_drag, c_grav, c_inv_dt, c_off_dt,
    out_droll, out_psi, out_impulse,
):  # fmt: skip
    """Advance each env by ``c_sub`` sub-steps in place (pos, vel, roll, theta, setpoint).

    ``setpoint`` enters as the armed set-point (old + change, clipped) and leaves as the one
    used: for a disarmed env, pi + atan2 of the rope's direction (the body hangs along it).
    """
    half = 0.5 * c_dt
    r = c_r
    r2 = r * r
    r2_floor = r2 * (1.0 + 1e-12)
    for i in range(roll.shape[0]):
        py, pz = pos[i, 0], pos[i, 1]
        vy, vz = vel[i, 0], vel[i, 1]
        rl, c, s, th, b = roll[i], cos_roll[i], sin_roll[i], theta[i], budget[i]
        ta = thrust_acc[i]
        th, _, _, ny, nz = _rope(s * c_off + py, c * -c_off + pz, th, r, r2_floor, r2)
        sp = math.pi + math.atan2(ny, -nz) if disarmed[i] else setpoint[i]
        impulse = 0.0
        droll = 0.0
        for _ in range(c_sub):
            droll = sp - rl
            droll *= c_gain
            droll = _min(_max(droll, -c_max_droll), c_max_droll)
            rl += droll
            # (c, s) turned by droll: cd = 1 - d2 (1/2 - d2/24), sd = droll (1 - d2 (1/6 - d2/120))
            d2 = droll * droll
            cd = 1.0 - (d2 * (-1.0 / 24.0) + 0.5) * d2
            sd = (1.0 - (d2 * (-1.0 / 120.0) + 1.0 / 6.0) * d2) * droll
            t1 = s * sd
            t2 = c * sd
            c = c * cd - t1
            s = s * cd + t2
            # a = thrust/m (-s, c) - g z - k |v| v
            kv = vy * vy
            kv += vz * vz
            kv = math.sqrt(kv) * c_drag
            ay = s * -ta - kv * vy
            az = c * ta - c_grav - kv * vz
            vy += ay * half
            vz += az * half
            qy = vy * c_dt + py
            qz = vz * c_dt + pz
            th, g, psi, gy, gz = _rope(s * c_off + qy, c * -c_off + qz, th, r, r2_floor, r2)
            # unilateral rope, position: q -= mu n_old, mu = max(g - budget, 0) / (grad . n_old)
            g -= b
            taut = 1.0 if g > 0.0 else 0.0
            mu = gy * ny + gz * nz
            mu = _max(g, 0.0) / mu
            py = qy - mu * ny
            pz = qz - mu * nz
            mu *= c_inv_dt
            vy -= mu * ny
            vz -= mu * nz
            vy += ay * half
            vz += az * half
            ny, nz = gy, gz
            # velocity: a taut rope stops A moving outwards; A moves with v + off droll/dt (c, s)
            t1 = droll * c_off_dt
            vn = (t1 * c + vy) * ny
            vn += (t1 * s + vz) * nz
            vn = _max(vn, 0.0) * taut
            vy -= vn * ny
            vz -= vn * nz
            impulse += mu
            impulse += vn
        th, _, _, psi = _tangent(s * c_off + py, c * -c_off + pz, th, r, r2_floor, r2)
        pos[i, 0], pos[i, 1] = py, pz
        vel[i, 0], vel[i, 1] = vy, vz
        roll[i], theta[i], setpoint[i] = rl, th, sp
        out_droll[i], out_psi[i], out_impulse[i] = droll, psi, impulse


def _jitted():
    """The loop and its helpers compiled (no fast-math: IEEE results)."""
    import numba

    jit = numba.njit(cache=False, fastmath=False, error_model="numpy")
    global _tangent, _rope, _max, _min
    _max, _min = jit(_max), jit(_min)
    _tangent, _rope = jit(_tangent), jit(_rope)
    return jit(_substeps_py)


def kernel_step(loop, p: FlipParams, state, roll_step_rad):
    """dynamics.step with its sub-steps done by ``loop`` (compiled or plain Python)."""
    dt, n = p.dt_s, state.n
    pos, vel = state.pos_m.copy(), state.vel_mps.copy()
    roll, theta = state.roll_rad.copy(), state.attach_angle_rad.copy()
    c, s = body_axes(roll)
    sp = np.broadcast_to(next_setpoint(state.roll_setpoint_rad, roll_step_rad), (n,)).copy()
    droll, psi, impulse = np.empty(n), np.empty(n), np.empty(n)
    loop(
        pos, vel, roll, c, s, theta, state.rope_budget_m, state.thrust_n / p.mass_kg, sp,
        state.disarmed, p.substeps, dt, p.attach_offset_m, p.branch_radius_m, p.roll_lag_gain,
        p.max_roll_rate_rad_s * dt, p.drag_per_mass_1_m, p.gravity_mps2, 1.0 / dt,
        p.attach_offset_m / dt, droll, psi, impulse,
    )  # fmt: skip
    return replace(
        state, pos_m=pos, vel_mps=vel, roll_rad=roll, roll_rate_rad_s=droll / dt,
        roll_setpoint_rad=sp, attach_angle_rad=theta,
        free_length_m=state.rope_budget_m + p.branch_radius_m * psi,
        tension_n=p.mass_kg * impulse / p.control_dt_s, time_s=state.time_s + p.control_dt_s,
    )  # fmt: skip


def random_states(p: FlipParams, n: int, seed: int):
    """States the flip sees and some it does not: any angle round the branch, 0.3-1.2 m from
    it, 2 m/s of velocity noise, any roll, thrust and slack, 30 % disarmed."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * math.pi, n)
    dist = rng.uniform(0.3, 1.2, n)
    roll = rng.uniform(-0.5 * math.pi, 1.5 * math.pi, n)
    state = make_state(
        p, np.column_stack([dist * np.cos(ang), dist * np.sin(ang)]),
        rng.normal(0.0, 2.0, (n, 2)), roll, slack_m=rng.choice([0.0, 0.005, 0.1], n),
        thrust_n=rng.uniform(0.0, p.max_thrust_n, n),
        roll_setpoint_rad=roll + rng.normal(0.0, 0.3, n),
    )  # fmt: skip
    return replace(state, disarmed=rng.random(n) < 0.3), rng.uniform(-0.1, 0.1, n)


_FIELDS = ("pos_m", "vel_mps", "roll_rad", "roll_rate_rad_s", "roll_setpoint_rad",
           "attach_angle_rad", "free_length_m", "tension_n", "time_s")  # fmt: skip


def same_bits(loop, p: FlipParams) -> bool:
    """Whether ``loop`` gives dynamics.step's bits on 2000 random states, 30 steps."""
    state, action = random_states(p, 2000, 0)
    ref = got = state
    for _ in range(30):
        ref, got = step(p, ref, action), kernel_step(loop, p, got, action)
    return all(np.array_equal(getattr(ref, f), getattr(got, f)) for f in _FIELDS)


def _best(f, reps: int, passes: int = 5) -> float:
    best = float("inf")
    for _ in range(passes):
        t0 = time.perf_counter()
        for _ in range(reps):
            f()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    p = FlipParams.from_scenario(load_scenario("paper"))
    t0 = time.perf_counter()
    compiled = _jitted()
    kernel_step(compiled, p, *random_states(p, 1, 0))
    compile_s = time.perf_counter() - t0
    report = {
        "compile_s": compile_s,
        "compiled_same_bits": same_bits(compiled, p),
        "rows": [],
    }
    for n, reps in ((1, 2000), (16, 1000), (256, 200), (4096, 20)):
        st, a = random_states(p, n, 1)
        ref = _best(lambda st=st, a=a: step(p, st, a), reps)
        comp = _best(lambda st=st, a=a: kernel_step(compiled, p, st, a), reps)
        plain = _best(lambda st=st, a=a: kernel_step(_substeps_py, p, st, a), max(1, reps // 20))
        report["rows"].append({
            "envs": n, "numpy_us": ref * 1e6, "compiled_us": comp * 1e6, "python_us": plain * 1e6,
            "compiled_x": ref / comp, "python_x": ref / plain,
            "compiled_env_steps_per_s": n / comp,
        })  # fmt: skip
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"compile {compile_s:.1f} s; compiled gives dynamics.step's bits: "
          f"{report['compiled_same_bits']}")  # fmt: skip
    print(f"{'envs':>6}{'numpy us':>12}{'numba us':>12}{'python us':>12}{'numba x':>9}{'py x':>7}")
    for r in report["rows"]:
        print(f"{r['envs']:>6}{r['numpy_us']:>12.1f}{r['compiled_us']:>12.1f}"
              f"{r['python_us']:>12.1f}{r['compiled_x']:>9.2f}{r['python_x']:>7.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
