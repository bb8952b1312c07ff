"""The MuJoCo plants from Python: the same MJCF (mjcf/<device>/scene.xml) stepped by Python's
`mujoco` package with the forcing written again here, independently of the Rust plant FMUs
(plant-models/), plus the README equations as ODEs for scipy, a ring-down fit for modal
identification, and drivers of `plant-tool sweep`.

The replicas follow the Rust code operation by operation (same order of floating-point
operations, the same libm functions through `math`), so with the same MuJoCo library they agree
with the FMUs to rounding; what they share with the FMUs is only the MJCF and MuJoCo itself.
"""
import math
import os
import subprocess

import numpy as np

from . import ROOT, RESULTS

MJCF = os.path.join(ROOT, 'mjcf')
PLANT_TOOL = os.path.join(ROOT, 'target', 'release', 'plant-tool')
K_B = 1.380649e-23
T_REF_DEGC = 22.9
DPS = math.pi / 180.0
M64 = (1 << 64) - 1


# ---- the seeded generator of fmu_estimator::noise (xoshiro256++ via SplitMix64, polar method) --
def _splitmix(x):
    x = (x + 0x9E3779B97F4A7C15) & M64
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return x, z ^ (z >> 31)


def _rotl(x, k):
    return ((x << k) | (x >> (64 - k))) & M64


class Rng:
    def __init__(self, seed):
        x = seed & M64
        s = []
        for _ in range(4):
            x, z = _splitmix(x)
            s.append(z)
        self.s = s
        self.spare = None

    def next_u64(self):
        s = self.s
        result = (_rotl((s[0] + s[3]) & M64, 23) + s[0]) & M64
        t = (s[1] << 17) & M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def uniform(self):
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def normal(self):
        if self.spare is not None:
            z, self.spare = self.spare, None
            return z
        while True:
            u = 2.0 * self.uniform() - 1.0
            v = 2.0 * self.uniform() - 1.0
            s = u * u + v * v
            if 0.0 < s < 1.0:
                m = math.sqrt(-2.0 * math.log(s) / s)
                self.spare = v * m
                return u * m

    def gaussian(self, sigma):
        return 0.0 if sigma == 0.0 else sigma * self.normal()


# ---- one MuJoCo step with custom forcing (plant_models::mj::Sim::step) ---------------------
def mj_step_forced(m, d, step, force):
    """One MuJoCo step of length `step` with the custom generalized forces `force(s, qpos, qvel)`
    (`s` the time since the step's start; returns nv numbers): with Euler written into
    qfrc_applied between mj_step1 and mj_step2 at the step's start, with any other integrator
    (RK4) added to qfrc_passive by the passive-force callback at each of the integrator's
    evaluations. `m.opt.timestep` is the nominal one again afterwards."""
    import mujoco
    dt = m.opt.timestep
    m.opt.timestep = step
    try:
        if m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER:
            mujoco.mj_step1(m, d)
            d.qfrc_applied[:] = force(0.0, d.qpos, d.qvel)
            mujoco.mj_step2(m, d)
        else:
            t0 = d.time

            def cb(m_, d_):
                f = force(d_.time - t0, d_.qpos, d_.qvel)
                for i in range(m_.nv):
                    d_.qfrc_passive[i] += f[i]
            mujoco.set_mjcb_passive(cb)
            try:
                mujoco.mj_step(m, d)
            finally:
                mujoco.set_mjcb_passive(None)
    finally:
        m.opt.timestep = dt


# ---- MJCF access -----------------------------------------------------------------------------
def load(device, timestep=None):
    """(model, data) of mjcf/<device>/scene.xml, optionally with another timestep."""
    import mujoco
    m = mujoco.MjModel.from_xml_path(os.path.join(MJCF, device, 'scene.xml'))
    if timestep:
        m.opt.timestep = timestep
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def numeric(m, name):
    import mujoco
    i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        raise KeyError(name)
    a, n = m.numeric_adr[i], m.numeric_size[i]
    return [float(x) for x in m.numeric_data[a:a + n]]


class Profile:
    """C(θ) = Cb + Σ Cᵢ exp(−((θ − cᵢ)/wᵢ)²) from the MJCF numerics <prefix>_C, _width, _center, _Cb."""

    def __init__(self, m, prefix):
        self.cb = numeric(m, prefix + '_Cb')[0]
        c = numeric(m, prefix + '_C')
        w = numeric(m, prefix + '_width')
        try:
            ctr = numeric(m, prefix + '_center')
        except KeyError:
            ctr = [0.0] * len(c)
        self.terms = list(zip(c, ctr, w))

    def c(self, th):
        s = 0.0
        for c, ctr, w in self.terms:
            u = (th - ctr) / w
            s += c * math.exp(-u * u)
        return self.cb + s

    def dc(self, th):
        s = 0.0
        for c, ctr, w in self.terms:
            u = (th - ctr) / w
            s += -2.0 * c * u / w * math.exp(-u * u)
        return s

    def stiffness_per_v2(self):
        """Small-angle electrostatic stiffness per volt² at θ = 0, −½C''(0) [N·m/(rad·V²)]
        (Σ Cᵢ/wᵢ² for centred terms; plant_models::profile::GaussianSum::stiffness_per_v2)."""
        s = 0.0
        for c, ctr, w in self.terms:
            u = -ctr / w
            s += -0.5 * c * (4.0 * u * u - 2.0) / (w * w) * math.exp(-u * u)
        return s


def substeps(h, dt):
    n = max(1, math.ceil((h / dt) * (1.0 - 1e-9)))
    return n, h - (n - 1) * dt


# ---- scanner ---------------------------------------------------------------------------------
class PyScanner:
    """MicroScannerPlant's physics in Python: mj_step1, τ = ½C_dr'(θ)(V² + V_c²/2) + ½C_s'(θ)V_bias²
    + thermal noise into qfrc_applied, mj_step2; substeps of a communication step as in the FMU."""

    def __init__(self, device, timestep=None, theta_start=0.0, omega_start=0.0, V_bias=10.0, V_carrier=0.0,
                 T_noise=300.0, seed=1):
        import mujoco
        self.mj = mujoco
        self.m, self.d = load(device, timestep)
        self.drive = Profile(self.m, 'drive')
        try:
            self.sense = Profile(self.m, 'sense')
        except KeyError:
            self.sense = None
        self.b = float(self.m.dof_damping[0])
        self.V_bias, self.V_carrier, self.T = V_bias, V_carrier, T_noise
        self.rng = Rng(seed)
        self.d.qpos[0] = theta_start
        self.d.qvel[0] = omega_start
        mujoco.mj_forward(self.m, self.d)

    @property
    def theta(self):
        return float(self.d.qpos[0])

    @property
    def omega(self):
        return float(self.d.qvel[0])

    def advance(self, t0, h, v0, dv):
        m, d = self.m, self.d
        dt = m.opt.timestep
        n, last = substeps(h, dt)
        vc = self.V_carrier
        for i in range(n):
            step = last if i + 1 == n else dt
            start = t0 + i * dt
            sigma = math.sqrt(2.0 * K_B * self.T * self.b / step) if self.T > 0.0 else 0.0
            noise = self.rng.gaussian(sigma)

            def force(s, q, v, start=start, noise=noise):
                volts = v0 + dv * (start + s - t0)
                th = float(q[0])
                v2 = volts * volts + 0.5 * vc * vc
                tau = 0.5 * self.drive.dc(th) * v2
                if self.sense is not None:
                    tau += 0.5 * self.sense.dc(th) * self.V_bias * self.V_bias
                return [tau + noise]
            mj_step_forced(m, d, step, force)


# ---- stage -----------------------------------------------------------------------------------
class PyStage:
    """PiezoStagePlant's physics in Python: PZT leg forces into qfrc_applied between mj_step1 and
    mj_step2 (Euler) or by the passive-force callback (RK4), and the gyro error model sampled on its
    own clock with cubic interpolation between steps."""

    JOINTS = ['x', 'y', 'z', 'rx', 'ry', 'rz']

    def __init__(self, timestep=None, compensation=True, gyro=None, seed=1):
        import mujoco
        self.mj = mujoco
        self.m, self.d = load('piezo_stage', timestep)
        m = self.m
        self.dof = [int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in self.JOINTS]
        self.qadr = [int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in self.JOINTS]
        s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, 'imu_gyro')
        self.gadr = int(m.sensor_adr[s])
        self.gain = numeric(m, 'pzt_gain')[0]
        self.arm = numeric(m, 'pzt_arm')[0]
        self.psi = numeric(m, 'pzt_misalignment')[0]
        self.delta = numeric(m, 'pzt_gain_mismatch')[0]
        self.residual = numeric(m, 'compensation_residual')[0]
        self.compensation = compensation
        self.g = dict(gyro or {})
        self.rng = Rng(seed)
        self.output = [0.0, 0.0, 0.0]
        self.started = False

    def forces(self, u):
        ux, uy, uz = u
        left = self.residual if self.compensation else 1.0
        two_ag = 2.0 * self.arm * self.gain
        return [0.0, 0.0, self.gain * (4.0 * uz + 2.0 * self.delta * uy),
                two_ag * (ux + math.sin(self.psi) * uy * left), two_ag * math.cos(self.psi) * uy, 0.0]

    def rate(self):
        return [float(self.d.sensordata[self.gadr + i]) for i in range(3)]

    # gyro model (plant_models::gyro)
    def _ideal(self, w, T):
        g = self.g
        dT = T - T_REF_DEGC
        out = []
        for i in range(3):
            x = w[i]
            for j in range(3):
                if j != i:
                    x += g['cross'][i][j] * w[j]
            out.append(g['sf'][i] * (1.0 + g['sf_tc'] * dT) * x + g['bias'][i] + g['bias_tc'] * dT)
        return out

    def _finish(self, x):
        g = self.g
        if g['full_scale'] > 0.0:
            x = min(max(x, -g['full_scale']), g['full_scale'])
        if g['lsb'] > 0.0:
            q = x / g['lsb']
            x = math.copysign(math.floor(abs(q) + 0.5), q) * g['lsb']
        return x

    def _anchor(self, t, w):
        g = self.g
        self.next = max(0.0, math.ceil((t - g['phase']) * g['rate']))
        self.next = int(self.next)
        self.prev_t, self.prev_w = t, w
        self.older = []  # up to two (t, w) before the previous observation, oldest first

    def _interpolate(self, ts, t, w):
        span = t - self.prev_t
        if not span > 0.0:
            return list(w)
        pts = self.older + [(self.prev_t, self.prev_w), (t, w)]
        out = [0.0, 0.0, 0.0]
        for j, (xj, yj) in enumerate(pts):
            lj = 1.0
            for k, (xk, _) in enumerate(pts):
                if k != j:
                    lj *= (ts - xk) / (xj - xk)
            for i in range(3):
                out[i] += lj * yj[i]
        return out

    def _observe(self, t, w, T):
        g = self.g
        while True:
            ts = g['phase'] + self.next / g['rate']
            if ts > t:
                break
            wi = self._interpolate(max(ts, self.prev_t), t, w)
            ideal = self._ideal(wi, T)
            for i in range(3):
                n = self.rng.gaussian(g['noise'])
                self.output[i] = self._finish(ideal[i] + n)
            self.next += 1
        if t > self.prev_t:
            self.older = (self.older + [(self.prev_t, self.prev_w)])[-2:]
        self.prev_t, self.prev_w = t, w

    def advance(self, t0, h, u, T):
        m, d, mj = self.m, self.d, self.mj
        if not self.started:
            self._anchor(t0, self.rate())
            self.started = True
        dt = m.opt.timestep
        n, last = substeps(h, dt)
        dof = self.dof
        for i in range(n):
            step = last if i + 1 == n else dt
            t = t0 + i * dt

            def force(s, q, v):
                f = self.forces(u)
                out = [0.0] * m.nv
                for j, a in enumerate(dof):
                    out[a] = f[j]
                return out
            mj_step_forced(m, d, step, force)
            if i > 0:
                self._observe(t, self.rate(), T)
        mj.mj_forward(m, d)
        self._observe(t0 + h, self.rate(), T)

    def q(self, i):
        return float(self.d.qpos[self.qadr[i]])

    def v(self, i):
        return float(self.d.qvel[self.dof[i]])


#: the gyro defaults of PiezoStagePlant's variable table, in the replica's layout
GYRO_DEFAULTS = dict(rate=7994.0, phase=37e-6, sf=[1.012, 1.0, 0.991], sf_tc=-4.2414e-3,
                     cross=[[0.0, 0.006, -0.004], [0.008, 0.0, 0.003], [-0.005, 0.007, 0.0]],
                     bias=[2.1 * DPS, -3.4 * DPS, 1.2 * DPS], bias_tc=0.02 * DPS, noise=0.1 * DPS,
                     full_scale=2000.0 * DPS, lsb=2000.0 / 32768.0 * DPS)


def identified_stiffness(device='scanner_ch5'):
    """The stiffness record of a scanner whose MJCF carries `identified_k` (the spring constant the
    dissertation fitted to a ring-down under the DC bias `identified_bias` on the drive electrodes)
    and the mechanical stiffness derived from it (mjcf/scanner_ch5/README.md):
    dict(k_identified, V_bias, kappa = −½C''(0), k_mech = k_identified − V_bias²·kappa,
    k_joint = the MJCF's joint stiffness)."""
    m, _ = load(device)
    k_id, vb = numeric(m, 'identified_k')[0], numeric(m, 'identified_bias')[0]
    kappa = Profile(m, 'drive').stiffness_per_v2()
    return dict(k_identified=k_id, V_bias=vb, kappa=kappa, k_mech=k_id - vb * vb * kappa,
                k_joint=float(m.jnt_stiffness[0]))


# ---- README equations as ODEs -----------------------------------------------------------------
def scanner_constants(device):
    """J, k, b and the profiles of a scanner, read from its MJCF."""
    m, _ = load(device)
    try:
        sense = Profile(m, 'sense')
    except KeyError:
        sense = None
    return dict(J=float(m.body_inertia[1][0]), k=float(m.jnt_stiffness[0]), b=float(m.dof_damping[0]),
                drive=Profile(m, 'drive'), sense=sense, dt=float(m.opt.timestep))


def scanner_ode(device, V, t_end, theta0=0.0, omega0=0.0, V_bias=10.0, V_carrier=0.0, t_eval=None,
                rtol=1e-12, atol=1e-15):
    """solve_ivp (DOP853) of J θ̈ + b θ̇ + k θ = ½C_dr'(θ)(V(t)² + V_c²/2) + ½C_s'(θ)V_bias²."""
    from scipy.integrate import solve_ivp
    c = scanner_constants(device)
    J, k, b, dr, se = c['J'], c['k'], c['b'], c['drive'], c['sense']

    def rhs(t, x):
        th, om = x
        v = V(t)
        tau = 0.5 * dr.dc(th) * (v * v + 0.5 * V_carrier * V_carrier)
        if se is not None:
            tau += 0.5 * se.dc(th) * V_bias * V_bias
        return [om, (tau - b * om - k * th) / J]
    return solve_ivp(rhs, (0.0, t_end), [theta0, omega0], method='DOP853', rtol=rtol, atol=atol,
                     t_eval=t_eval, dense_output=True)


# ---- modal identification ----------------------------------------------------------------------
def fit_ringdown(t, y):
    """Least-squares fit of y = c + A·exp(−σ t)·cos(ω_d t + φ); returns dict(f_n, zeta, c, A, rms)
    with ω_n = sqrt(ω_d² + σ²), ζ = σ/ω_n."""
    from scipy.optimize import least_squares
    t = np.asarray(t, float) - t[0]
    y = np.asarray(y, float)
    c0 = float(np.mean(y[len(y) // 2:]))
    yy = y - c0
    # frequency guess: FFT peak with parabolic refinement
    n = len(yy)
    spec = np.abs(np.fft.rfft(yy * np.hanning(n), 8 * n))
    i = int(np.argmax(spec[1:])) + 1
    if 1 <= i < len(spec) - 1:
        a, b_, c_ = spec[i - 1], spec[i], spec[i + 1]
        i = i + 0.5 * (a - c_) / (a - 2 * b_ + c_)
    f0 = i / (8 * n * (t[1] - t[0]))
    env = np.abs(yy)
    q = n // 4
    e1, e2 = env[:q].max(), env[-q:].max()
    sig0 = max(1e-9, math.log(max(e1, 1e-300) / max(e2, 1e-300)) / (t[-1] - t[q]) if e2 > 0 else 1.0)
    A0 = e1
    ph0 = math.atan2(-yy[1] if n > 1 else 0.0, yy[0])
    scale = max(np.max(np.abs(yy)), 1e-300)

    def res(p):
        c, A, s, w, ph = p
        return (c + A * np.exp(-s * t) * np.cos(w * t + ph) - y) / scale
    best = None
    for ph in (ph0, 0.0, math.pi / 2, math.pi, -math.pi / 2):
        r = least_squares(res, [c0, A0, sig0, 2 * math.pi * f0, ph], x_scale='jac', xtol=1e-15, ftol=1e-15, gtol=1e-15,
                          max_nfev=2000)
        if best is None or r.cost < best.cost:
            best = r
    c, A, s, w, ph = best.x
    wn = math.sqrt(w * w + s * s)
    return dict(f_n=wn / (2 * math.pi), zeta=s / wn, c=c, A=abs(A), rms=float(np.sqrt(np.mean(best.fun ** 2))) * scale)


def sine_amplitude(t, y, f):
    """Amplitude and phase of the component at f (least squares with offset)."""
    t = np.asarray(t, float)
    w = 2 * math.pi * f
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(X, np.asarray(y, float), rcond=None)[0]
    return math.hypot(a, b), math.atan2(b, a)


# ---- plant-tool sweeps ------------------------------------------------------------------------
def run_sweep(device, out, trace=None, **kv):
    """`plant-tool sweep <device> key=value...`; returns the rows of `out` as a structured array."""
    args = [PLANT_TOOL, 'sweep', device, f'out={out}'] + ([f'trace={trace}'] if trace else [])
    args += [f'{k}={v}' for k, v in kv.items()]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f'plant-tool sweep failed ({r.returncode}): {r.stderr}')
    return np.genfromtxt(out, delimiter=',', names=True)


def lock_range(rows, tol=5e-4, min_amp=1e-3):
    """Driven windows where the motion runs at half the drive frequency (|f_motion/(f_drive/2) − 1|
    ≤ tol) at an amplitude above min_amp: (highest, lowest) locked drive frequency, or None."""
    ok = (rows['driven'] == 1) & (np.abs(rows['lock_ratio'] - 1.0) <= tol) & (rows['theta_amp_rad'] >= min_amp)
    if not ok.any():
        return None
    f = rows['f_drive_hz'][ok]
    return float(f.max()), float(f.min())


def results_dir():
    os.makedirs(RESULTS, exist_ok=True)
    return RESULTS
