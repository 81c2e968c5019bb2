//! One time step of every lane, as a plain list of calls in the scalar stepper's order
//! (`stepper::simulate`): history terms, contact terms, the coupling solve, the Newmark
//! update, the tracked points, the metrics.

use super::coupling::{LaneCoupling, LaneSolution};
use super::data::{LaneData, LaneModel};
use super::metrics::LaneMetrics;
use super::{L, W};
use crate::model::modal_model::ShapeEval;
use crate::model::profile::{Elevation, ProfileTable};
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS};

/// The track profile of a group: smooth (compiled away) or each lane's own table.
pub(crate) trait LaneProfile: Sync {
    /// Whether each lane needs its table built.
    const TABLES: bool;
    fn at(tables: &[Option<ProfileTable>; W], x: &L, line: usize) -> (L, L);
}

pub(crate) struct SmoothLanes;

impl LaneProfile for SmoothLanes {
    const TABLES: bool = false;
    #[inline(always)]
    fn at(_: &[Option<ProfileTable>; W], _: &L, _: usize) -> (L, L) {
        ([0.0; W], [0.0; W])
    }
}

pub(crate) struct TableLanes;

impl LaneProfile for TableLanes {
    const TABLES: bool = true;
    #[inline(always)]
    fn at(tables: &[Option<ProfileTable>; W], x: &L, line: usize) -> (L, L) {
        let (mut r, mut s) = ([0.0; W], [0.0; W]);
        for l in 0..W {
            if let Some(t) = &tables[l] {
                (r[l], s[l]) = t.at(x[l], line);
            }
        }
        (r, s)
    }
}

/// Σ_i a_i b_i per lane, in `stepper::dot`'s order.
#[inline(always)]
fn dot_lanes(a: &[f64], b: &[L]) -> L {
    let mut s = [-0.0; W];
    for (x, y) in a.iter().zip(b) {
        for l in 0..W {
            s[l] += x * y[l];
        }
    }
    s
}

/// Advances every live lane one step; returns which lanes' states are finite.
#[inline(always)]
pub(crate) fn step<S: ShapeEval, C: LaneCoupling, P: LaneProfile, const DAMPED: bool>(
    m: &LaneModel<S>,
    coupling: &C,
    d: &mut LaneData,
    acc: &mut LaneMetrics,
    sol: &mut LaneSolution,
) -> [bool; W] {
    let nb = *m.newmark();
    let (n, nc, dofs) = (m.n, m.nc, m.dofs);
    for l in 0..W {
        d.step[l] += d.live[l] as usize;
        d.time[l] = d.step[l] as f64 * nb.dt;
    }
    // History terms of the structure (vq, rq) and of the car (vy, car_rhs).
    for i in 0..n {
        for l in 0..W {
            let (q, qd, qdd) = (d.q[i][l], d.qd[i][l], d.qdd[i][l]);
            d.vq[i][l] = nb.velocity_history(q, qd, qdd);
            d.rq[i][l] = nb.inertia_history(q, qd, qdd) + d.cmodal[i][l] * d.vq[i][l];
        }
    }
    let mut vy = [[0.0; W]; MAX_DOFS];
    let mut car_rhs = [[0.0; W]; MAX_DOFS];
    for k in 0..dofs {
        for l in 0..W {
            let (y, yd, ydd) = (d.y[k][l], d.yd[k][l], d.ydd[k][l]);
            vy[k][l] = nb.velocity_history(y, yd, ydd);
            car_rhs[k][l] = d.mass[k][l] * nb.inertia_history(y, yd, ydd) + d.gravity_load[k][l];
        }
    }
    // Contact positions, shapes and the terms of F_c = g_c l_c·y − ψ_c·q + r_c.
    let mm = m.points.moments;
    let mut r = [[0.0; W]; MAX_CONTACTS];
    for c in 0..nc {
        for l in 0..W {
            d.xc[c][l] = d.speed[l] * d.time[l] - d.offset[c][l];
        }
        m.shapes.eval_residual_lanes::<DAMPED, W>(
            &d.xc[c],
            m.rail[c],
            &mut d.phi[c * n..(c + 1) * n],
            &mut d.slope[c * n..(c + 1) * n],
            &mut d.residual[c * mm..(c + 1) * mm],
        );
        if DAMPED {
            let mut pv = [-0.0; W];
            for i in 0..n {
                for l in 0..W {
                    let cv = d.damping[c][l] * d.speed[l];
                    let (p, s) = (d.phi[c * n + i][l], d.slope[c * n + i][l]);
                    d.psi[c * n + i][l] = d.g[c][l] * p + cv * s;
                    pv[l] += p * d.vq[i][l];
                }
            }
            let lev = &d.lever[c];
            for l in 0..W {
                let ly = lev[0][l] * vy[0][l] + lev[1][l] * vy[1][l] + lev[2][l] * vy[2][l];
                r[c][l] = d.damping[c][l] * (pv[l] - ly);
            }
        } else {
            for i in 0..n {
                for l in 0..W {
                    d.psi[c * n + i][l] = d.g[c][l] * d.phi[c * n + i][l];
                }
            }
        }
        // The profile: e = l·y − w − r, ė with ṙ = v r′.
        let (elev, slope) = P::at(&d.profile, &d.xc[c], m.rail[c]);
        for l in 0..W {
            r[c][l] -= d.stiffness[c][l] * elev[l] + d.damping[c][l] * d.speed[l] * slope[l];
        }
    }
    coupling.solve(m, d, &r, &car_rhs, sol);
    // Newmark update; a lane is finite while its state is.
    let mut finite = [false; W];
    let mut sum_q = [-0.0; W];
    for i in 0..n {
        for l in 0..W {
            let (vel, a) = nb.update(d.q[i][l], d.qd[i][l], d.qdd[i][l], d.q1[i][l]);
            d.q[i][l] = d.q1[i][l];
            d.qd[i][l] = vel;
            d.qdd[i][l] = a;
            sum_q[l] += d.q[i][l];
        }
    }
    for k in 0..dofs {
        for l in 0..W {
            let (vel, a) = nb.update(d.y[k][l], d.yd[k][l], d.ydd[k][l], sol.y[k][l]);
            d.y[k][l] = sol.y[k][l];
            d.yd[k][l] = vel;
            d.ydd[k][l] = a;
        }
    }
    for l in 0..W {
        let (mut sy, mut syd) = (-0.0, -0.0);
        for k in 0..MAX_DOFS {
            sy += d.y[k][l];
            syd += d.yd[k][l];
        }
        finite[l] = (sum_q[l] + sy + syd).is_finite();
    }
    d.force_old2 = d.force_old;
    d.force_old = d.force;
    d.force = sol.force;
    // The tracked points: deflections (with the moments' static correction) and the
    // accelerations at the deflection points.
    let points = m.points;
    for (p, w) in d.wpoint.iter_mut().enumerate() {
        *w = dot_lanes(&points.phi[p * n..(p + 1) * n], &d.q);
    }
    let first = d.wpoint.len() - mm;
    for j in 0..mm {
        let mut sum = [-0.0; W];
        for c in 0..nc {
            for l in 0..W {
                sum[l] += d.force[c][l] * d.residual[c * mm + j][l];
            }
        }
        for l in 0..W {
            d.wpoint[first + j][l] += sum[l];
        }
    }
    for (p, a) in d.apoint.iter_mut().enumerate() {
        *a = dot_lanes(&points.phi[p * n..(p + 1) * n], &d.qdd);
    }
    // The metrics: the solver's counts always, the response while finite.
    acc.record_solver(&d.live, &sol.iterations, &sol.converged);
    let mut on = [false; W];
    let (mut car_accel, mut car_disp) = ([0.0; W], [0.0; W]);
    for l in 0..W {
        on[l] = d.live[l] && finite[l];
        car_accel[l] = d.ydd[0][l].abs();
        car_disp[l] = (d.y[0][l] - d.y_start[l]).abs();
    }
    acc.record_points(&on, &d.wpoint);
    acc.record_point_accels(&on, &d.apoint);
    acc.record_contacts(
        &on,
        &d.time,
        nb.dt,
        &d.force[..nc],
        &d.wheels[..nc],
        &d.active[..nc],
        &d.xc[..nc],
    );
    acc.record_car(&on, &car_accel, &car_disp);
    finite
}

/// The tracked points' deflections of every lane (a lane's start).
pub(crate) fn point_deflections<S: ShapeEval>(m: &LaneModel<S>, d: &mut LaneData) {
    let n = m.n;
    for (p, w) in d.wpoint.iter_mut().enumerate() {
        *w = dot_lanes(&m.points.phi[p * n..(p + 1) * n], &d.q);
    }
}
