//! The dynamics of one rigid body on three slides and three hinges in series — the stage's MJCF
//! (`x`, `y`, `z` along the world axes, then `rx`, `ry`, `rz` about the body's x, y, z axes as
//! rotated by the hinges before them, the centre of mass at the joints' origin) — in closed form,
//! for the plant's own RK4 steps. MuJoCo defines the model and is its reference: a body is taken
//! only when MuJoCo's own mass matrix, bias forces, passive forces and gyro reading agree with
//! these equations to 1e-12 at probe states ([`RigidBody::from_mujoco`]); otherwise the plant
//! evaluates MuJoCo's functions at every stage.
//!
//! Orientation `R = Rx(rx)·Ry(ry)·Rz(rz)`; the body-frame angular velocity is `ω = J(ry, rz)·ṙ`
//! with the columns `j₁ = (cos rz·cos ry, −sin rz·cos ry, sin ry)`, `j₂ = (sin rz, cos rz, 0)`,
//! `j₃ = (0, 0, 1)`. With the body's mass `m` and principal inertia `I` (diagonal, about the
//! centre of mass), the translations are `m·ẍ = f` and the rotations (Euler's equations mapped by
//! virtual work) `Jᵀ·(I·ω̇ + ω × I·ω) = τ`, `ω̇ = J·r̈ + J̇·ṙ`: the mass matrix `JᵀIJ`, the bias
//! `Jᵀ(I·J̇ṙ + ω × Iω)`.
use serde::{Deserialize, Serialize};

use crate::mj::Sim;

/// Mass \[kg\] and principal moments \[kg·m²\] of the body, the joints' springs and dampers, and the
/// address of each joint (x, y, z, rx, ry, rz) in `qpos` / `qvel`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RigidBody {
    pub mass: f64,
    pub inertia: [f64; 3],
    pub stiffness: [f64; 6],
    pub damping: [f64; 6],
}

/// `J` (columns j₁, j₂, j₃ as rows of the array: `j[c][i]`) and its partial derivatives.
fn jacobian(ry: f64, rz: f64) -> ([[f64; 3]; 3], [[f64; 3]; 3]) {
    let (sy, cy) = ry.sin_cos();
    let (sz, cz) = rz.sin_cos();
    let j = [[cz * cy, -sz * cy, sy], [sz, cz, 0.0], [0.0, 0.0, 1.0]];
    // d j1/d ry, d j1/d rz, d j2/d rz (the others are zero)
    let d = [[-cz * sy, sz * sy, cy], [-sz * cy, -cz * cy, 0.0], [cz, -sz, 0.0]];
    (j, d)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

impl RigidBody {
    /// Body-frame angular velocity (what a gyro on a site aligned with the body reads).
    pub fn rate(&self, q: &[f64; 6], v: &[f64; 6]) -> [f64; 3] {
        let (j, _) = jacobian(q[4], q[5]);
        [0, 1, 2].map(|i| j[0][i] * v[3] + j[1][i] * v[4] + j[2][i] * v[5])
    }

    /// The rotational mass matrix `JᵀIJ` and bias `Jᵀ(I·J̇ṙ + ω × Iω)`.
    fn rotation(&self, q: &[f64; 6], v: &[f64; 6]) -> ([[f64; 3]; 3], [f64; 3]) {
        let (j, d) = jacobian(q[4], q[5]);
        let r = [v[3], v[4], v[5]];
        let w: [f64; 3] = [0, 1, 2].map(|i| j[0][i] * r[0] + j[1][i] * r[1] + j[2][i] * r[2]);
        let iw = [0, 1, 2].map(|i| self.inertia[i] * w[i]);
        // J̇ṙ = (∂j1/∂ry·ṙy + ∂j1/∂rz·ṙz)·ṙx + ∂j2/∂rz·ṙz·ṙy
        let jd: [f64; 3] = [0, 1, 2].map(|i| (d[0][i] * r[1] + d[1][i] * r[2]) * r[0] + d[2][i] * r[2] * r[1]);
        let gyro = cross(w, iw);
        let body = [0, 1, 2].map(|i| self.inertia[i] * jd[i] + gyro[i]);
        let bias = [0, 1, 2].map(|c| j[c][0] * body[0] + j[c][1] * body[1] + j[c][2] * body[2]);
        let mut m = [[0.0; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                m[a][b] = (0..3).map(|i| j[a][i] * self.inertia[i] * j[b][i]).sum();
            }
        }
        (m, bias)
    }

    /// The accelerations under the generalized forces `f` (joint order x … rz) at (q, v): the
    /// joints' springs and dampers, the bias, the mass matrix.
    pub fn acceleration(&self, q: &[f64; 6], v: &[f64; 6], f: &[f64; 6]) -> [f64; 6] {
        let g: [f64; 6] = std::array::from_fn(|k| f[k] - self.stiffness[k] * q[k] - self.damping[k] * v[k]);
        let (m, bias) = self.rotation(q, v);
        let t = [g[3] - bias[0], g[4] - bias[1], g[5] - bias[2]];
        let r = solve3(&m, t);
        [g[0] / self.mass, g[1] / self.mass, g[2] / self.mass, r[0], r[1], r[2]]
    }

    /// The body of `sim` if MuJoCo's dynamics are these equations: six joints `x y z rx ry rz`
    /// (slides along, hinges about the unit axes, in that order, at `qpos`/`qvel` 0…5), the
    /// mass matrix, bias forces, passive forces and the gyro sensor `gyro` of MuJoCo itself
    /// equal to this model's at probe states (tilts to 20 mrad, rates to 100 rad/s) within
    /// 1e-12 of their scale. The simulation's state is restored.
    pub fn from_mujoco(sim: &mut Sim, joints: &[&str; 6], gyro: &str) -> Result<Option<RigidBody>, String> {
        if !sim.is_unconstrained_chain() || sim.model().nv != 6 {
            return Ok(None);
        }
        for (i, name) in joints.iter().enumerate() {
            if sim.joint(name)? != (i, i) || sim.joint_axis(name)? != unit(i % 3) {
                return Ok(None);
            }
            let slide = sim.joint_is_slide(name)?;
            if slide != (i < 3) {
                return Ok(None);
            }
        }
        let gadr = sim.sensor(gyro, 3)?;
        let saved = sim.state();
        let zeros: Vec<(usize, f64)> = (0..6).map(|k| (k, 0.0)).collect();
        sim.set_qpos_qvel(&zeros, &zeros)?;
        let m0 = sim.mass_matrix()?;
        let mass = m0[0];
        let rb = RigidBody {
            mass,
            inertia: [m0[3 * 6 + 3], m0[4 * 6 + 4], m0[5 * 6 + 5]],
            stiffness: std::array::from_fn(|k| sim.joint_spring(joints[k]).map(|s| s.0).unwrap_or(f64::NAN)),
            damping: std::array::from_fn(|k| sim.joint_spring(joints[k]).map(|s| s.1).unwrap_or(f64::NAN)),
        };
        let mut ok = mass > 0.0 && rb.inertia.iter().all(|&x| x > 0.0) && (m0[7] - mass).abs() <= 1e-12 * mass;
        ok &= rb.stiffness.iter().chain(&rb.damping).all(|x| x.is_finite());
        for probe in 0..5u32 {
            let x = |k: usize, s: f64| s * (((probe * 7 + k as u32 * 3) % 11) as f64 / 5.0 - 1.0);
            let q: [f64; 6] = std::array::from_fn(|k| x(k, if k < 3 { 1e-5 } else { 2e-2 }));
            let v: [f64; 6] = std::array::from_fn(|k| x(k + 2, if k < 3 { 1.0 } else { 100.0 }));
            let qp: Vec<(usize, f64)> = (0..6).map(|k| (k, q[k])).collect();
            let vp: Vec<(usize, f64)> = (0..6).map(|k| (k, v[k])).collect();
            sim.set_qpos_qvel(&qp, &vp)?;
            let mm = sim.mass_matrix()?;
            let (bias, passive) = sim.bias_and_passive();
            let (mr, br) = rb.rotation(&q, &v);
            let scale_m = mm.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
            for a in 0..6 {
                for b in 0..6 {
                    let want = if a < 3 || b < 3 {
                        if a == b {
                            mass
                        } else {
                            0.0
                        }
                    } else {
                        mr[a - 3][b - 3]
                    };
                    let s = if a < 3 || b < 3 { mass } else { scale_m.max(rb.inertia[0]) };
                    ok &= (mm[a * 6 + b] - want).abs() <= 1e-12 * s;
                }
            }
            let bscale = br.iter().fold(0.0f64, |a, &b| a.max(b.abs())).max(1e-300);
            for k in 0..6 {
                let want = if k < 3 { 0.0 } else { br[k - 3] };
                ok &= (bias[k] - want).abs() <= 1e-12 * bscale;
                let p = -rb.stiffness[k] * q[k] - rb.damping[k] * v[k];
                let ps = (rb.stiffness[k] * q[k]).abs() + (rb.damping[k] * v[k]).abs();
                ok &= (passive[k] - p).abs() <= 1e-12 * ps.max(1e-300);
            }
            let w = rb.rate(&q, &v);
            let ws = w.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
            for (i, wi) in w.iter().enumerate() {
                ok &= (sim.sensordata(gadr + i) - wi).abs() <= 1e-12 * ws;
            }
        }
        sim.set_state(&saved)?;
        Ok(ok.then_some(rb))
    }
}

fn unit(i: usize) -> [f64; 3] {
    let mut e = [0.0; 3];
    e[i] = 1.0;
    e
}

/// `m·x = b` for a symmetric positive definite 3×3 `m` (Cholesky).
fn solve3(m: &[[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let l00 = m[0][0].sqrt();
    let l10 = m[1][0] / l00;
    let l20 = m[2][0] / l00;
    let l11 = (m[1][1] - l10 * l10).sqrt();
    let l21 = (m[2][1] - l20 * l10) / l11;
    let l22 = (m[2][2] - l20 * l20 - l21 * l21).sqrt();
    let y0 = b[0] / l00;
    let y1 = (b[1] - l10 * y0) / l11;
    let y2 = (b[2] - l20 * y0 - l21 * y1) / l22;
    let x2 = y2 / l22;
    let x1 = (y1 - l21 * x2) / l11;
    let x0 = (y0 - l10 * x1 - l20 * x2) / l00;
    [x0, x1, x2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_3x3_solve_inverts_a_positive_definite_matrix() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let x = solve3(&m, [1.0, -2.0, 0.5]);
        for r in 0..3 {
            let b: f64 = (0..3).map(|c| m[r][c] * x[c]).sum();
            assert!((b - [1.0, -2.0, 0.5][r]).abs() < 1e-14, "{r}: {b}");
        }
    }
}
