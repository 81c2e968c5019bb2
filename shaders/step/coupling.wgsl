// The coupling solve: prescribed forces, trains of axle loads, the paper's iteration (in
// contact space or over the modes) and the monolithic coupled solve
// (src/stepper/iterative.rs, src/stepper/coupled.rs, src/stepper/train.rs).

// The car's 3 × 3 system (padded DOFs carry identity rows) by Cramer's rule, as the CPU's
// solve_car; a is row-major.
fn solve_car(a: array<real, 9>, b: array<real, 3>) -> array<real, 3> {
    let c00 = a[4] * a[8] - a[5] * a[7];
    let c01 = a[5] * a[6] - a[3] * a[8];
    let c02 = a[3] * a[7] - a[4] * a[6];
    let inv_det = real(1.0) / (a[0] * c00 + a[1] * c01 + a[2] * c02);
    let x0 = b[0] * c00 + a[1] * (b[2] * a[5] - b[1] * a[8]) + a[2] * (b[1] * a[7] - b[2] * a[4]);
    let x1 = a[0] * (b[1] * a[8] - b[2] * a[5]) + b[0] * c01 + a[2] * (b[2] * a[3] - b[1] * a[6]);
    let x2 = a[0] * (b[2] * a[4] - b[1] * a[7]) + a[1] * (b[1] * a[6] - b[2] * a[3]) + b[0] * c02;
    return array<real, 3>(x0 * inv_det, x1 * inv_det, x2 * inv_det);
}

// The force model: the contact forces are given, the step is one modal solve.
fn prescribed_solve(s: u32) -> Solution {
    for (var c = 0u; c < NC; c++) { force[c] = par(s, P_PRESCRIBED + c); }
    modal_response();
    return Solution(real(0.0), real(0.0), real(0.0), 1u, true);
}

// The first contact of the train not yet past the end of the structure: contacts are
// front first, so those that have left are a prefix, and the window only moves forward.
var<private> train_lo: u32;

// A train (as the CPU's train lanes, src/stepper/lockstep/train.rs): the forces of the contacts on the structure,
// q1 = D⁻¹ (rq + Σ_c φ_c F_c). Train table k: [offset, count] at TRAIN_TABLE + 2k, then
// offsets, rails and forces of its contacts.
fn train_solve(s: u32, time: real) -> Solution {
    let k = u32(par(s, P_TRAIN));
    let base = u32(model[TRAIN_TABLE + 2u * k]);
    let count = u32(model[TRAIN_TABLE + 2u * k + 1u]);
    let front = par(s, P_SPEED) * time;
    let length = model[LENGTH];
    for (var i = 0u; i < N; i++) { q1[i] = rq[i]; }
    moments_clear();
    for (var c = train_lo; c < count; c++) {
        let offset = model[base + c];
        if (offset > front) { break; }
        if (offset < front - length) { train_lo = c + 1u; continue; }
        eval_shapes(0u, front - offset, u32(model[base + count + c]));
        let f = model[base + 2u * count + c];
        for (var i = 0u; i < N; i++) { q1[i] += phi[i] * f; }
        moments_add(0u, f);
    }
    for (var i = 0u; i < N; i++) { q1[i] *= dinv[i]; }
    return Solution(real(0.0), real(0.0), real(0.0), 1u, true);
}

// The car's Newmark equation with the rail terms fixed (iterative coupling): the forces
// go to `force`; the active set is searched by trial with the unilateral law.
fn car_solve(s: u32, rail: array<real, MAX_CONTACTS>) -> Solution {
    var trials = 1u;
    if (UNILATERAL) { trials = 2u * NC + 2u; }
    var y = array<real, 3>(real(0.0), real(0.0), real(0.0));
    for (var t = 0u; t < trials; t++) {
        var a = array<real, 9>(car_diag[0], real(0.0), real(0.0), real(0.0), car_diag[1], real(0.0), real(0.0), real(0.0), car_diag[2]);
        var b = array<real, 3>(car_rhs[0], car_rhs[1], car_rhs[2]);
        for (var c = 0u; c < NC; c++) {
            if (UNILATERAL && !in_contact[c]) { continue; }
            for (var row = 0u; row < MAX_DOFS; row++) {
                let lr = lever(s, c, row);
                for (var col = 0u; col < MAX_DOFS; col++) { a[row * 3u + col] += g[c] * lr * lever(s, c, col); }
                b[row] -= lr * (r[c] - rail[c]);
            }
        }
        y = solve_car(a, b);
        var settled = true;
        for (var c = 0u; c < NC; c++) {
            let f = g[c] * lever_dot(s, c, y[0], y[1], y[2]) - rail[c] + r[c];
            if (UNILATERAL) {
                let now = f <= real(0.0);
                settled = settled && (now == in_contact[c]);
                in_contact[c] = now;
                force[c] = select(real(0.0), f, now);
            } else {
                force[c] = f;
            }
        }
        if (settled) { return Solution(y[0], y[1], y[2], 1u, true); }
    }
    return Solution(y[0], y[1], y[2], 1u, false);
}

// A sum of squares rounded below zero is zero (NaN is kept: never converged).
fn non_negative(x: real) -> real { return select(x, real(0.0), x < real(0.0)); }

// As the CPU (src/stepper/iterative.rs): in contact space up to two contacts, where it
// pays; over the modes with more.
const CONTACT_SPACE_CONTACTS: u32 = 2u;

fn iterative_solve(s: u32, prev: array<real, MAX_CONTACTS>) -> Solution {
    if (NC <= CONTACT_SPACE_CONTACTS) { return iterative_solve_contacts(s, prev); }
    return iterative_solve_modes(s, prev);
}

// The paper's iterative coupling in contact space (src/stepper/iterative.rs, ContactTerms),
// from the forces extrapolated from the last three steps. Every iterate of the structure is
// u + Σ_c D⁻¹φ_c g_c and every answer q′ = u + Σ_c D⁻¹φ_c F_c, so the rail terms and the
// convergence norms are combinations of sums over the modes formed once a step. Norms of
// a = q′'s step part and b = its total without the contact forces: u − q0 and u in f64, u and
// q0 + u in f32 (increments).
fn iterative_solve_contacts(s: u32, prev: array<real, MAX_CONTACTS>) -> Solution {
    var g: array<real, MAX_CONTACTS>;
    for (var c = 0u; c < NC; c++) { g[c] = real(3.0) * prev[c] - real(3.0) * f_old[c] + f_old2[c]; }
    var psi_u: array<real, MAX_CONTACTS>;
    var psi_dph: array<real, MAX_CONTACTS * MAX_CONTACTS>;
    var gram: array<real, MAX_CONTACTS * MAX_CONTACTS>;
    var dph_a: array<real, MAX_CONTACTS>;
    var dph_b: array<real, MAX_CONTACTS>;
    var aa = real(0.0); var bb = real(0.0);
    for (var i = 0u; i < N; i++) {
        var a = u[i] - q[i];
        var b = u[i];
        if (INCREMENTS) { a = u[i]; b = q[i] + u[i]; }
        aa += a * a; bb += b * b;
        for (var c = 0u; c < NC; c++) {
            let p = psi[c * N + i];
            let dc = dph[c * N + i];
            psi_u[c] += p * u[i];
            dph_a[c] += dc * a;
            dph_b[c] += dc * b;
            for (var k = 0u; k < NC; k++) {
                psi_dph[c * MAX_CONTACTS + k] += p * dph[k * N + i];
                gram[c * MAX_CONTACTS + k] += dc * dph[k * N + i];
            }
        }
    }
    var iterations = 0u;
    loop {
        iterations++;
        // The iterate's rail terms ψ_c · q⁽ᵏ⁾ = ψ_c·u + Σ_k ψ_c·D⁻¹φ_k g_k.
        var rail: array<real, MAX_CONTACTS>;
        for (var c = 0u; c < NC; c++) {
            var acc = psi_u[c];
            for (var k = 0u; k < NC; k++) { acc += psi_dph[c * MAX_CONTACTS + k] * g[k]; }
            rail[c] = acc;
        }
        let car = car_solve(s, rail);
        // ‖q′ − q⁽ᵏ⁾‖² = δᵀHδ (δ = F − g), ‖q′ − q0‖² and ‖q′‖² from the sums.
        var dhd = real(0.0); var fhf = real(0.0); var fa = real(0.0); var fb = real(0.0);
        for (var c = 0u; c < NC; c++) {
            var hd = real(0.0); var hf = real(0.0);
            for (var k = 0u; k < NC; k++) {
                let h = gram[c * MAX_CONTACTS + k];
                hd += h * (force[k] - g[k]);
                hf += h * force[k];
            }
            dhd += (force[c] - g[c]) * hd;
            fhf += force[c] * hf;
            fa += force[c] * dph_a[c];
            fb += force[c] * dph_b[c];
        }
        let diff2 = non_negative(dhd);
        let step2 = non_negative(aa + real(2.0) * fa + fhf);
        let norm2 = non_negative(bb + real(2.0) * fb + fhf);
        // NaN compares false: a blown-up iteration never counts as converged.
        let converged = car.converged && sqrt(diff2) <= TOL_EPS * (sqrt(step2) + TOL_FLOOR * sqrt(norm2));
        if (converged || iterations >= MAX_IT) {
            modal_response();
            return Solution(car.y0, car.y1, car.y2, iterations, converged);
        }
        // The relaxed next iterate: g + w (F − g).
        for (var c = 0u; c < NC; c++) { g[c] += TOL_RELAX * (force[c] - g[c]); }
    }
    // Not reached: the loop returns.
    return Solution(real(0.0), real(0.0), real(0.0), iterations, false);
}

// The paper's iterative coupling over the modes (more contacts than CONTACT_SPACE_CONTACTS),
// from the forces extrapolated from the last three steps.
fn iterative_solve_modes(s: u32, prev: array<real, MAX_CONTACTS>) -> Solution {
    var guess: array<real, MAX_CONTACTS>;
    for (var c = 0u; c < NC; c++) { guess[c] = real(3.0) * prev[c] - real(3.0) * f_old[c] + f_old2[c]; }
    for (var i = 0u; i < N; i++) {
        var acc = u[i];
        for (var c = 0u; c < NC; c++) { acc += dph[c * N + i] * guess[c]; }
        qk[i] = acc;
    }
    var rail: array<real, MAX_CONTACTS>;
    for (var c = 0u; c < NC; c++) {
        var acc = real(0.0);
        for (var i = 0u; i < N; i++) { acc += psi[c * N + i] * qk[i]; }
        rail[c] = acc;
    }
    var iterations = 0u;
    loop {
        iterations++;
        let car = car_solve(s, rail);
        // One pass over the modes: q′, the norms of the convergence test, the relaxed next
        // iterate and its rail terms.
        var diff2 = real(0.0); var step2 = real(0.0); var norm2 = real(0.0);
        var next: array<real, MAX_CONTACTS>;
        for (var i = 0u; i < N; i++) {
            var qp = u[i];
            for (var c = 0u; c < NC; c++) { qp += dph[c * N + i] * force[c]; }
            q1[i] = qp;
            let d = qp - qk[i];
            var e = qp - q[i];
            var total = qp;
            if (INCREMENTS) { e = qp; total = q[i] + qp; }
            diff2 += d * d; step2 += e * e; norm2 += total * total;
            let qn = qk[i] + TOL_RELAX * d;
            qk[i] = qn;
            for (var c = 0u; c < NC; c++) { next[c] += psi[c * N + i] * qn; }
        }
        // NaN compares false: a blown-up iteration never counts as converged.
        let converged = car.converged && sqrt(diff2) <= TOL_EPS * (sqrt(step2) + TOL_FLOOR * sqrt(norm2));
        if (converged || iterations >= MAX_IT) {
            return Solution(car.y0, car.y1, car.y2, iterations, converged);
        }
        rail = next;
    }
    // Not reached: the loop returns.
    return Solution(real(0.0), real(0.0), real(0.0), iterations, false);
}

// The exact coupled step: F = S⁻¹(G Lᵀ y + h), (a0 M + L S⁻¹ G Lᵀ) y = rhs − L S⁻¹ h.
// Its iteration count is the active-set trials it took, as on the CPU.
fn coupled_solve(s: u32) -> Solution {
    var cpl: array<real, MAX_CONTACTS * MAX_CONTACTS>;
    var h: array<real, MAX_CONTACTS>;
    for (var c = 0u; c < NC; c++) {
        for (var d = 0u; d < NC; d++) {
            var acc = real(0.0);
            for (var i = 0u; i < N; i++) { acc += psi[c * N + i] * dph[d * N + i]; }
            cpl[c * MAX_CONTACTS + d] = acc;
        }
        var pu = real(0.0);
        for (var i = 0u; i < N; i++) { pu += psi[c * N + i] * u[i]; }
        h[c] = r[c] - pu;
    }
    var trials = 1u;
    if (UNILATERAL) { trials = 2u * NC + 2u; }
    var y = array<real, 3>(real(0.0), real(0.0), real(0.0));
    for (var t = 0u; t < trials; t++) {
        // S (identity rows for inactive contacts) and the XC right-hand sides: g_c lever_c
        // (one per car DOF), then h_c.
        var m: array<real, MAX_CONTACTS * MAX_CONTACTS>;
        var x: array<real, MAX_CONTACTS * XC>;
        for (var c = 0u; c < MAX_CONTACTS; c++) {
            for (var d = 0u; d < MAX_CONTACTS; d++) { m[c * MAX_CONTACTS + d] = select(real(0.0), real(1.0), c == d); }
            for (var j = 0u; j < XC; j++) { x[c * XC + j] = real(0.0); }
        }
        for (var c = 0u; c < NC; c++) {
            if (UNILATERAL && !in_contact[c]) { continue; }
            for (var d = 0u; d < NC; d++) {
                if (!UNILATERAL || in_contact[d]) { m[c * MAX_CONTACTS + d] += cpl[c * MAX_CONTACTS + d]; }
            }
            for (var k = 0u; k < MAX_DOFS; k++) { x[c * XC + k] = g[c] * lever(s, c, k); }
            x[c * XC + MAX_DOFS] = h[c];
        }
        // Gaussian elimination with partial pivoting (NC ≤ MAX_CONTACTS).
        for (var k = 0u; k < NC; k++) {
            var p = k;
            for (var i = k + 1u; i < NC; i++) { if (abs(m[i * MAX_CONTACTS + k]) > abs(m[p * MAX_CONTACTS + k])) { p = i; } }
            if (p != k) {
                for (var j = 0u; j < MAX_CONTACTS; j++) { let tmp = m[k * MAX_CONTACTS + j]; m[k * MAX_CONTACTS + j] = m[p * MAX_CONTACTS + j]; m[p * MAX_CONTACTS + j] = tmp; }
                for (var j = 0u; j < XC; j++) { let tmp = x[k * XC + j]; x[k * XC + j] = x[p * XC + j]; x[p * XC + j] = tmp; }
            }
            for (var i = k + 1u; i < NC; i++) {
                let f = m[i * MAX_CONTACTS + k] / m[k * MAX_CONTACTS + k];
                for (var j = k; j < MAX_CONTACTS; j++) { m[i * MAX_CONTACTS + j] -= f * m[k * MAX_CONTACTS + j]; }
                for (var j = 0u; j < XC; j++) { x[i * XC + j] -= f * x[k * XC + j]; }
            }
        }
        for (var kk = 0u; kk < NC; kk++) {
            let k = NC - 1u - kk;
            for (var j = 0u; j < XC; j++) {
                var acc = x[k * XC + j];
                for (var i = k + 1u; i < NC; i++) { acc -= m[k * MAX_CONTACTS + i] * x[i * XC + j]; }
                x[k * XC + j] = acc / m[k * MAX_CONTACTS + k];
            }
        }
        var a = array<real, 9>(car_diag[0], real(0.0), real(0.0), real(0.0), car_diag[1], real(0.0), real(0.0), real(0.0), car_diag[2]);
        var b = array<real, 3>(car_rhs[0], car_rhs[1], car_rhs[2]);
        for (var c = 0u; c < NC; c++) {
            for (var row = 0u; row < MAX_DOFS; row++) {
                let lr = lever(s, c, row);
                for (var col = 0u; col < MAX_DOFS; col++) { a[row * 3u + col] += lr * x[c * XC + col]; }
                b[row] -= lr * x[c * XC + MAX_DOFS];
            }
        }
        y = solve_car(a, b);
        for (var c = 0u; c < NC; c++) {
            force[c] = x[c * XC] * y[0] + x[c * XC + 1u] * y[1] + x[c * XC + 2u] * y[2] + x[c * XC + MAX_DOFS];
        }
        modal_response();
        if (!UNILATERAL) { return Solution(y[0], y[1], y[2], t + 1u, true); }
        // The force each spring would carry at this solution; compressive ⇒ in contact.
        var settled = true;
        for (var c = 0u; c < NC; c++) {
            var pq = real(0.0);
            for (var i = 0u; i < N; i++) { pq += psi[c * N + i] * q1[i]; }
            let f = g[c] * lever_dot(s, c, y[0], y[1], y[2]) - pq + r[c];
            let now = f <= real(0.0);
            settled = settled && (now == in_contact[c]);
            in_contact[c] = now;
        }
        if (settled) { return Solution(y[0], y[1], y[2], t + 1u, true); }
    }
    return Solution(y[0], y[1], y[2], trials, false);
}
