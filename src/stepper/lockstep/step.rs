//! One time step of every lane, as a plain list of calls: history terms, contact terms, the
//! coupling solve, the Newmark update, the tracked points, the metrics (the GPU kernel's
//! stages, in the same order: `shaders/step/`). Each line is a whole-lane expression, every
//! lane the same operations in the same order.

use super::coupling::{LaneCoupling, LaneSolution};
use super::data::{LaneData, LaneModel};
use super::lanes::{History, L, Mask, W, dot, lever_dot, point_sums, update_modes};
use crate::metrics::LaneMetrics;
use crate::model::modal_model::ShapeEval;
use crate::model::profile::{Elevation, ProfileTable};
use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS};
use crate::stepper::correct_moments;

/// Each lane's profile r, r′ at its wheel: from its table, 0 where it has none (a smooth
/// track: r = r′ = 0).
#[inline(always)]
pub(crate) fn profile_at(tables: &[Option<ProfileTable>; W], x: &L, line: usize) -> (L, L) {
    let (mut r, mut s) = (L::ZERO, L::ZERO);
    for l in 0..W {
        if let Some(t) = &tables[l] {
            (r[l], s[l]) = t.at(x[l], line);
        }
    }
    (r, s)
}

/// Advances every live lane one step; returns which lanes' states are finite.
#[inline(always)]
pub(crate) fn step<S: ShapeEval, C: LaneCoupling, V: pulp::Simd>(
    simd: V,
    m: &LaneModel<S>,
    coupling: &C,
    d: &mut LaneData,
    acc: &mut LaneMetrics<L>,
    sol: &mut LaneSolution,
) -> Mask {
    let newmark = *m.newmark();
    let (n, nc, dofs) = (m.n, m.nc, m.dofs);
    d.clock.tick(newmark.dt);
    // History terms of the structure (vq, rq) and of the car (vy, car_rhs).
    let history = History::new(simd, &newmark);
    history.modes(&d.q, &d.qd, &d.qdd, &d.cmodal, &mut d.vq, &mut d.rq);
    let mut vy = [L::ZERO; MAX_DOFS];
    let mut car_rhs = [L::ZERO; MAX_DOFS];
    for k in 0..dofs {
        let (y, yd, ydd) = (d.y[k], d.yd[k], d.ydd[k]);
        vy[k] = history.velocity(&y, &yd, &ydd);
        car_rhs[k] =
            d.mass[k] * (newmark.a0 * y + newmark.a2 * yd + newmark.a3 * ydd) + d.gravity_load[k];
    }
    // Contact positions, shapes and the terms of F_c = g_c l_c·y − ψ_c·q + r_c (ψ on the
    // instruction set's registers: `L::lanewise`).
    let (add, mul) = (|a, b| simd.add_f64s(a, b), |a, b| simd.mul_f64s(a, b));
    let mm = m.points.moments;
    let mut r = [L::ZERO; MAX_CONTACTS];
    let rough = d.profile.iter().any(Option::is_some);
    for c in 0..nc {
        let xc = d.speed * d.clock.time - d.offset[c];
        d.xc[c] = xc;
        let (phi, slope, residual) = (
            bytemuck::cast_slice_mut(&mut d.phi[c * n..(c + 1) * n]),
            bytemuck::cast_slice_mut(&mut d.slope[c * n..(c + 1) * n]),
            bytemuck::cast_slice_mut(&mut d.residual[c * mm..(c + 1) * mm]),
        );
        let cache = &mut d.elements[c];
        if m.damped {
            m.shapes.eval_residual_lanes::<true, W, V>(
                simd, &xc.0, m.rail[c], cache, phi, slope, residual,
            );
        } else {
            m.shapes.eval_residual_lanes::<false, W, V>(
                simd, &xc.0, m.rail[c], cache, phi, slope, residual,
            );
        }
        let g = d.g[c];
        let phi = &d.phi[c * n..(c + 1) * n];
        let psi = &mut d.psi[c * n..(c + 1) * n];
        if m.damped {
            let cv = d.damping[c] * d.speed;
            let slope = &d.slope[c * n..(c + 1) * n];
            for ((s, p), ds) in psi.iter_mut().zip(phi).zip(slope) {
                *s = L::lanewise::<V, 4>([&g, p, &cv, ds], |[g, p, cv, ds]| {
                    add(mul(g, p), mul(cv, ds))
                });
            }
            r[c] = d.damping[c] * (dot(phi, &d.vq) - lever_dot(&d.lever[c], &vy));
        } else {
            for (s, p) in psi.iter_mut().zip(phi) {
                *s = L::lanewise::<V, 2>([&g, p], |[g, p]| mul(g, p));
            }
        }
        // The profile: e = l·y − w − r, ė with ṙ = v r′. On a smooth track that term is
        // +0 (k, c finite and ≥ 0, v > 0: validated), and r − 0 is r: skipped where no
        // lane has a table.
        if rough {
            let (elev, slope) = profile_at(&d.profile, &xc, m.rail[c]);
            r[c] -= d.stiffness[c] * elev + d.damping[c] * d.speed * slope;
        }
    }
    solve_apart(simd, m, coupling, d, &r, &car_rhs, sol);
    // Newmark update (`Newmark::update`); a lane is finite while its state is.
    let sum_q = update_modes(&newmark, &mut d.q, &mut d.qd, &mut d.qdd, &d.q1);
    for k in 0..dofs {
        let y1 = sol.y[k];
        (d.yd[k], d.ydd[k]) = newmark.update(d.y[k], d.yd[k], d.ydd[k], y1);
        d.y[k] = y1;
    }
    let mut sy = L::NEG_ZERO;
    let mut syd = L::NEG_ZERO;
    for k in 0..MAX_DOFS {
        sy += d.y[k];
        syd += d.yd[k];
    }
    let total = sum_q + sy + syd;
    let mut finite = [false; W];
    for l in 0..W {
        finite[l] = total[l].is_finite();
    }
    d.force_old2 = d.force_old;
    d.force_old = d.force;
    d.force = sol.force;
    // The tracked points: deflections (with the moments' static correction) and the
    // accelerations at the deflection points.
    point_sums(&m.points.phi, n, &d.q, &mut d.wpoint);
    correct_moments(mm, &d.force[..nc], &d.residual, &mut d.wpoint);
    point_sums(&m.points.phi, n, &d.qdd, &mut d.apoint);
    // The metrics: the solver's counts always, the response while finite.
    acc.record_solver(&d.clock.live, &sol.iterations, &sol.converged);
    let mut on = [false; W];
    for l in 0..W {
        on[l] = d.clock.live[l] && finite[l];
    }
    acc.record_points(simd, &on, &d.wpoint);
    acc.record_point_accels(simd, &on, &d.apoint);
    acc.record_contacts(
        &on,
        &d.clock.time,
        newmark.dt,
        &d.force[..nc],
        &d.wheels[..nc],
        |c| d.active[c],
        &d.xc[..nc],
    );
    acc.record_car(&on, &d.ydd[0].abs(), &(d.y[0] - d.y_start).abs());
    finite
}

/// The tracked points' deflections of every lane (a lane's start).
pub(crate) fn point_deflections<S: ShapeEval>(m: &LaneModel<S>, d: &mut LaneData) {
    point_sums(&m.points.phi, m.n, &d.q, &mut d.wpoint);
}

/// The coupling solve as a function of its own: `#[inline(never)]` and without target
/// features itself, so that `pulp`'s entry inside it (with the instruction set's features)
/// cannot be inlined back into the step and is compiled apart from it.
#[inline(never)]
fn solve_apart<S: ShapeEval, C: LaneCoupling, V: pulp::Simd>(
    simd: V,
    m: &LaneModel<S>,
    coupling: &C,
    d: &mut LaneData,
    r: &[L; MAX_CONTACTS],
    car_rhs: &[L; MAX_DOFS],
    sol: &mut LaneSolution,
) {
    struct Op<'a, 'b, S: ShapeEval, C> {
        m: &'a LaneModel<'b, S>,
        coupling: &'a C,
        d: &'a mut LaneData,
        r: &'a [L; MAX_CONTACTS],
        car_rhs: &'a [L; MAX_DOFS],
        sol: &'a mut LaneSolution,
    }
    impl<S: ShapeEval, C: LaneCoupling> pulp::WithSimd for Op<'_, '_, S, C> {
        type Output = ();
        #[inline(always)]
        fn with_simd<V: pulp::Simd>(self, simd: V) {
            self.coupling
                .solve(simd, self.m, self.d, self.r, self.car_rhs, self.sol)
        }
    }
    simd.vectorize(Op {
        m,
        coupling,
        d,
        r,
        car_rhs,
        sol,
    });
}
