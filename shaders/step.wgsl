// vbisweep: one invocation advances one scenario by up to `chunk.count` Newmark steps,
// with the structure–car coupling solved inside every step. It is the CPU stepper
// (src/stepper/) line by line; the host (src/backend/gpu.rs) fills the placeholders
// {{…}} once per sweep, so sizes, method and contact law are compile-time constants.
//
// Layouts (all `real`, scenario-major with a fixed stride; offsets from the host):
//   model:   [omega n][node x per rail][values nodes·n per rail][slopes …][point φ np·n]
//   params:  per scenario, PARAM_STRIDE reals (see P_* below)
//   state:   per scenario, STATE_STRIDE reals (see S_* below)
//   metrics: per scenario, METRIC_STRIDE reals (see M_* below)

alias real = {{REAL}};

const N: u32 = {{N}}u;            // modes
const NC: u32 = {{NC}}u;          // contacts
const DOFS: u32 = {{DOFS}}u;      // vehicle DOFs (0: prescribed forces)
const NP: u32 = {{NP}}u;          // tracked points (mid-spans, then monitors)
const COUPLED: bool = {{COUPLED}};
const UNILATERAL: bool = {{UNILATERAL}};
const DAMPED: bool = {{DAMPED}};
const MAX_IT: u32 = {{MAX_IT}}u;
// Increments (f32): the step solves for Δq = q1 − q0 and Δy = y1 − y0, so that the
// large a0·q terms of Newmark cancel analytically instead of in rounding; the contact
// terms carry the start-of-step forces. f64 keeps totals, exactly as the CPU stepper.
const INCREMENTS: bool = {{INCREMENTS}};

{{CONSTS}}

struct Chunk {
    first_step: u32,   // 1-based index of the first step of this dispatch
    count: u32,
    scenarios: u32,
    _pad: u32,
};

@group(0) @binding(0) var<storage, read> model: array<real>;
@group(0) @binding(1) var<storage, read> bins: array<u32>;
@group(0) @binding(2) var<storage, read> params: array<real>;
@group(0) @binding(3) var<storage, read_write> state: array<real>;
@group(0) @binding(4) var<storage, read_write> metrics: array<real>;
@group(0) @binding(5) var<uniform> chunk: Chunk;

var<private> q: array<real, N>;
var<private> qd: array<real, N>;
var<private> qdd: array<real, N>;
var<private> q1: array<real, N>;
var<private> rq: array<real, N>;
var<private> vq: array<real, N>;
var<private> u: array<real, N>;
var<private> qk: array<real, N>;
var<private> dinv: array<real, N>;
var<private> cmodal: array<real, N>;
var<private> phi: array<real, NC_N>;
var<private> dphi_x: array<real, NC_N>;   // slopes dφ/dx
var<private> psi: array<real, NC_N>;
var<private> dph: array<real, NC_N>;      // D⁻¹ φ_c

// Hermite shapes of all modes at x on rail line `rail` into phi/dphi_x at contact c.
fn eval_shapes(c: u32, x: real, rail: u32) {
    let nodes = u32(model[RAIL_NODES + rail]);
    let xo = u32(model[RAIL_X_OFF + rail]);
    let x0 = model[xo];
    let x1 = model[xo + nodes - 1u];
    if (!(x >= x0 && x <= x1)) {
        for (var i = 0u; i < N; i++) { phi[c * N + i] = real(0.0); dphi_x[c * N + i] = real(0.0); }
        return;
    }
    // Element lookup as ElementIndex::element: bins, then a short forward scan.
    let bo = u32(model[RAIL_BIN_OFF + rail]);
    let nb = u32(model[RAIL_BINS + rail]);
    let inv_w = model[RAIL_BIN_INV + rail];
    let b = min(u32(max((x - x0) * inv_w, real(0.0))), nb - 1u);
    var e = bins[bo + b];
    let last = nodes - 2u;
    while (e < last && x > model[xo + e + 1u]) { e++; }
    let xa = model[xo + e];
    let h = model[xo + e + 1u] - xa;
    let s = (x - xa) / h;
    let s2 = s * s;
    let s3 = s2 * s;
    let n1 = real(1.0) - real(3.0) * s2 + real(2.0) * s3;
    let n2 = h * (s - real(2.0) * s2 + s3);
    let n3 = real(3.0) * s2 - real(2.0) * s3;
    let n4 = h * (s3 - s2);
    let d1 = (real(6.0) * s2 - real(6.0) * s) / h;
    let d2 = real(1.0) - real(4.0) * s + real(3.0) * s2;
    let d3 = (real(6.0) * s - real(6.0) * s2) / h;
    let d4 = real(3.0) * s2 - real(2.0) * s;
    let vo = u32(model[RAIL_VAL_OFF + rail]);
    let so = u32(model[RAIL_SLOPE_OFF + rail]);
    let a = e * N;
    let bb = (e + 1u) * N;
    for (var i = 0u; i < N; i++) {
        let va = model[vo + a + i];
        let ta = model[so + a + i];
        let vb = model[vo + bb + i];
        let tb = model[so + bb + i];
        phi[c * N + i] = n1 * va + n2 * ta + n3 * vb + n4 * tb;
        if (DAMPED) { dphi_x[c * N + i] = d1 * va + d2 * ta + d3 * vb + d4 * tb; }
    }
}

fn par(s: u32, k: u32) -> real { return params[s * PARAM_STRIDE + k]; }

// Newmark constants.
fn nm(k: u32) -> real { return model[NEWMARK + k]; }

struct CarSol { y0: real, y1: real, ok: bool, };

var<private> force: array<real, 4>;
var<private> in_contact: array<bool, 4>;
var<private> g: array<real, 4>;
var<private> r: array<real, 4>;

// The car's Newmark equation with the rail terms fixed (iterative coupling).
fn car_solve(s: u32, rail: array<real, 4>, car_diag: array<real, 2>, car_rhs: array<real, 2>) -> CarSol {
    var trials = 1u;
    if (UNILATERAL) { trials = 2u * NC + 2u; }
    var y0 = real(0.0);
    var y1 = real(0.0);
    for (var t = 0u; t < trials; t++) {
        var a00 = car_diag[0]; var a01 = real(0.0); var a10 = real(0.0); var a11 = car_diag[1];
        var b0 = car_rhs[0]; var b1 = car_rhs[1];
        for (var c = 0u; c < NC; c++) {
            if (UNILATERAL && !in_contact[c]) { continue; }
            let l0 = par(s, P_LEVER + 2u * c);
            let l1 = par(s, P_LEVER + 2u * c + 1u);
            a00 += g[c] * l0 * l0; a01 += g[c] * l0 * l1; a10 += g[c] * l1 * l0; a11 += g[c] * l1 * l1;
            b0 -= l0 * (r[c] - rail[c]); b1 -= l1 * (r[c] - rail[c]);
        }
        let det = a00 * a11 - a01 * a10;
        y0 = (b0 * a11 - a01 * b1) / det;
        y1 = (a00 * b1 - a10 * b0) / det;
        var settled = true;
        for (var c = 0u; c < NC; c++) {
            let f = g[c] * (par(s, P_LEVER + 2u * c) * y0 + par(s, P_LEVER + 2u * c + 1u) * y1) - rail[c] + r[c];
            if (UNILATERAL) {
                let now = f <= real(0.0);
                settled = settled && (now == in_contact[c]);
                in_contact[c] = now;
                force[c] = select(real(0.0), f, now);
            } else {
                force[c] = f;
            }
        }
        if (settled) { return CarSol(y0, y1, true); }
    }
    return CarSol(y0, y1, false);
}

// The exact coupled step: F = S⁻¹(G Lᵀ y + h), (a0 M + L S⁻¹ G Lᵀ) y = rhs − L S⁻¹ h.
fn coupled_solve(s: u32, car_diag: array<real, 2>, car_rhs: array<real, 2>) -> CarSol {
    var cpl: array<real, 16>;
    var h: array<real, 4>;
    for (var c = 0u; c < NC; c++) {
        for (var d = 0u; d < NC; d++) {
            var acc = real(0.0);
            for (var i = 0u; i < N; i++) { acc += psi[c * N + i] * dph[d * N + i]; }
            cpl[c * 4u + d] = acc;
        }
        var pu = real(0.0);
        for (var i = 0u; i < N; i++) { pu += psi[c * N + i] * u[i]; }
        h[c] = r[c] - pu;
    }
    var trials = 1u;
    if (UNILATERAL) { trials = 2u * NC + 2u; }
    var y0 = real(0.0);
    var y1 = real(0.0);
    for (var t = 0u; t < trials; t++) {
        // S (4×4, identity rows for inactive contacts) and the 3 right-hand sides.
        var m: array<real, 16>;
        var x: array<real, 12>;
        for (var c = 0u; c < 4u; c++) {
            for (var d = 0u; d < 4u; d++) { m[c * 4u + d] = select(real(0.0), real(1.0), c == d); }
            x[c * 3u] = real(0.0); x[c * 3u + 1u] = real(0.0); x[c * 3u + 2u] = real(0.0);
        }
        for (var c = 0u; c < NC; c++) {
            if (UNILATERAL && !in_contact[c]) { continue; }
            for (var d = 0u; d < NC; d++) {
                if (!UNILATERAL || in_contact[d]) { m[c * 4u + d] += cpl[c * 4u + d]; }
            }
            x[c * 3u] = g[c] * par(s, P_LEVER + 2u * c);
            x[c * 3u + 1u] = g[c] * par(s, P_LEVER + 2u * c + 1u);
            x[c * 3u + 2u] = h[c];
        }
        // Gaussian elimination with partial pivoting (NC ≤ 4).
        for (var k = 0u; k < NC; k++) {
            var p = k;
            for (var i = k + 1u; i < NC; i++) { if (abs(m[i * 4u + k]) > abs(m[p * 4u + k])) { p = i; } }
            if (p != k) {
                for (var j = 0u; j < 4u; j++) { let tmp = m[k * 4u + j]; m[k * 4u + j] = m[p * 4u + j]; m[p * 4u + j] = tmp; }
                for (var j = 0u; j < 3u; j++) { let tmp = x[k * 3u + j]; x[k * 3u + j] = x[p * 3u + j]; x[p * 3u + j] = tmp; }
            }
            for (var i = k + 1u; i < NC; i++) {
                let f = m[i * 4u + k] / m[k * 4u + k];
                for (var j = k; j < 4u; j++) { m[i * 4u + j] -= f * m[k * 4u + j]; }
                for (var j = 0u; j < 3u; j++) { x[i * 3u + j] -= f * x[k * 3u + j]; }
            }
        }
        for (var kk = 0u; kk < NC; kk++) {
            let k = NC - 1u - kk;
            for (var j = 0u; j < 3u; j++) {
                var acc = x[k * 3u + j];
                for (var i = k + 1u; i < NC; i++) { acc -= m[k * 4u + i] * x[i * 3u + j]; }
                x[k * 3u + j] = acc / m[k * 4u + k];
            }
        }
        var a00 = car_diag[0]; var a01 = real(0.0); var a10 = real(0.0); var a11 = car_diag[1];
        var b0 = car_rhs[0]; var b1 = car_rhs[1];
        for (var c = 0u; c < NC; c++) {
            let l0 = par(s, P_LEVER + 2u * c);
            let l1 = par(s, P_LEVER + 2u * c + 1u);
            a00 += l0 * x[c * 3u]; a01 += l0 * x[c * 3u + 1u]; b0 -= l0 * x[c * 3u + 2u];
            a10 += l1 * x[c * 3u]; a11 += l1 * x[c * 3u + 1u]; b1 -= l1 * x[c * 3u + 2u];
        }
        let det = a00 * a11 - a01 * a10;
        y0 = (b0 * a11 - a01 * b1) / det;
        y1 = (a00 * b1 - a10 * b0) / det;
        for (var c = 0u; c < NC; c++) { force[c] = x[c * 3u] * y0 + x[c * 3u + 1u] * y1 + x[c * 3u + 2u]; }
        for (var i = 0u; i < N; i++) {
            var acc = u[i];
            for (var c = 0u; c < NC; c++) { acc += dph[c * N + i] * force[c]; }
            q1[i] = acc;
        }
        if (!UNILATERAL) { return CarSol(y0, y1, true); }
        var settled = true;
        for (var c = 0u; c < NC; c++) {
            var pq = real(0.0);
            for (var i = 0u; i < N; i++) { pq += psi[c * N + i] * q1[i]; }
            let f = g[c] * (par(s, P_LEVER + 2u * c) * y0 + par(s, P_LEVER + 2u * c + 1u) * y1) - pq + r[c];
            let now = f <= real(0.0);
            settled = settled && (now == in_contact[c]);
            in_contact[c] = now;
        }
        if (settled) { return CarSol(y0, y1, true); }
    }
    return CarSol(y0, y1, false);
}

fn point_deflection(p: u32) -> real {
    var w = real(0.0);
    for (var i = 0u; i < N; i++) { w += model[POINT_PHI + p * N + i] * q[i]; }
    return w;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = gid.x;
    if (s >= chunk.scenarios) { return; }
    let so = s * STATE_STRIDE;
    let mo = s * METRIC_STRIDE;
    let steps = u32(par(s, P_STEPS));
    if (chunk.first_step > steps || metrics[mo + M_NONFINITE] >= real(0.0)) { return; }

    // Load the state.
    for (var i = 0u; i < N; i++) {
        q[i] = state[so + S_Q + i]; qd[i] = state[so + S_QD + i]; qdd[i] = state[so + S_QDD + i];
    }
    var y = array<real, 2>(state[so + S_Y], state[so + S_Y + 1u]);
    var yd = array<real, 2>(state[so + S_YD], state[so + S_YD + 1u]);
    var ydd = array<real, 2>(state[so + S_YDD], state[so + S_YDD + 1u]);
    var f_old: array<real, 4>;
    var f_old2: array<real, 4>;
    for (var c = 0u; c < 4u; c++) {
        force[c] = state[so + S_F + c]; f_old[c] = state[so + S_F1 + c]; f_old2[c] = state[so + S_F2 + c];
        in_contact[c] = state[so + S_ACTIVE + c] > real(0.5);
    }
    let v = par(s, P_SPEED);
    let zeta = par(s, P_ZETA);
    let dt = nm(0u);
    let gamma = nm(1u);
    let a0 = nm(2u); let a1 = nm(3u); let a2 = nm(4u); let a3 = nm(5u); let a4 = nm(6u); let a5 = nm(7u);
    for (var i = 0u; i < N; i++) {
        let w = model[OMEGA + i];
        cmodal[i] = real(2.0) * zeta * w;
        dinv[i] = real(1.0) / (w * w + a0 + a1 * cmodal[i]);
    }
    for (var c = 0u; c < NC; c++) { g[c] = par(s, P_STIFF + c) + a1 * par(s, P_DAMP + c); }
    var car_diag = array<real, 2>(real(1.0), real(1.0));
    for (var k = 0u; k < DOFS; k++) { car_diag[k] = a0 * par(s, P_MASS + k); }
    let wheel_load = par(s, P_WHEEL_LOAD);

    let end = min(steps, chunk.first_step + chunk.count - 1u);
    for (var step = chunk.first_step; step <= end; step++) {
        let time = real(step) * dt;
        for (var i = 0u; i < N; i++) {
            vq[i] = a1 * q[i] + a4 * qd[i] + a5 * qdd[i];
            if (INCREMENTS) {
                // rq − D q0, with the a0 q0 and a1 c q0 terms cancelled by hand.
                let w = model[OMEGA + i];
                rq[i] = a2 * qd[i] + a3 * qdd[i] + cmodal[i] * (a4 * qd[i] + a5 * qdd[i]) - w * w * q[i];
            } else {
                rq[i] = a0 * q[i] + a2 * qd[i] + a3 * qdd[i] + cmodal[i] * vq[i];
            }
        }
        var vy = array<real, 2>(real(0.0), real(0.0));
        var car_rhs = array<real, 2>(real(0.0), real(0.0));
        for (var k = 0u; k < DOFS; k++) {
            vy[k] = a1 * y[k] + a4 * yd[k] + a5 * ydd[k];
            if (INCREMENTS) {
                car_rhs[k] = par(s, P_MASS + k) * (a2 * yd[k] + a3 * ydd[k]) + par(s, P_GRAVITY + k);
            } else {
                car_rhs[k] = par(s, P_MASS + k) * (a0 * y[k] + a2 * yd[k] + a3 * ydd[k]) + par(s, P_GRAVITY + k);
            }
        }
        var xc: array<real, 4>;
        for (var c = 0u; c < NC; c++) {
            xc[c] = v * time - par(s, P_OFFSET + c);
            eval_shapes(c, xc[c], u32(par(s, P_RAIL + c)));
            let cd = par(s, P_DAMP + c);
            r[c] = real(0.0);
            if (DAMPED) {
                var pv = real(0.0);
                for (var i = 0u; i < N; i++) {
                    psi[c * N + i] = g[c] * phi[c * N + i] + cd * v * dphi_x[c * N + i];
                    pv += phi[c * N + i] * vq[i];
                }
                r[c] = cd * (pv - (par(s, P_LEVER + 2u * c) * vy[0] + par(s, P_LEVER + 2u * c + 1u) * vy[1]));
            } else {
                for (var i = 0u; i < N; i++) { psi[c * N + i] = g[c] * phi[c * N + i]; }
            }
            if (INCREMENTS) {
                // F_c = g l·y1 − ψ·q1 + r = (g l·y0 − ψ·q0 + r) + g l·Δy − ψ·Δq.
                var pq = real(0.0);
                for (var i = 0u; i < N; i++) { pq += psi[c * N + i] * q[i]; }
                r[c] += g[c] * (par(s, P_LEVER + 2u * c) * y[0] + par(s, P_LEVER + 2u * c + 1u) * y[1]) - pq;
            }
        }
        // u = D⁻¹ rq, D⁻¹ φ_c.
        for (var i = 0u; i < N; i++) { u[i] = dinv[i] * rq[i]; }
        for (var c = 0u; c < NC; c++) {
            for (var i = 0u; i < N; i++) { dph[c * N + i] = dinv[i] * phi[c * N + i]; }
        }
        var prev: array<real, 4>;
        for (var c = 0u; c < 4u; c++) { prev[c] = force[c]; }
        var sol: CarSol;
        var iterations = 1u;
        var converged = true;
        if (DOFS == 0u) {
            for (var c = 0u; c < NC; c++) { force[c] = par(s, P_PRESCRIBED + c); }
            for (var i = 0u; i < N; i++) {
                var acc = u[i];
                for (var c = 0u; c < NC; c++) { acc += dph[c * N + i] * force[c]; }
                q1[i] = acc;
            }
            sol = CarSol(real(0.0), real(0.0), true);
        } else if (COUPLED) {
            sol = coupled_solve(s, car_diag, car_rhs);
            converged = sol.ok;
            iterations = 1u;
        } else {
            // Predictor: forces extrapolated quadratically from the last three steps.
            var guess: array<real, 4>;
            for (var c = 0u; c < NC; c++) { guess[c] = real(3.0) * prev[c] - real(3.0) * f_old[c] + f_old2[c]; }
            for (var i = 0u; i < N; i++) {
                var acc = u[i];
                for (var c = 0u; c < NC; c++) { acc += dph[c * N + i] * guess[c]; }
                qk[i] = acc;
            }
            var rail: array<real, 4>;
            for (var c = 0u; c < NC; c++) {
                var acc = real(0.0);
                for (var i = 0u; i < N; i++) { acc += psi[c * N + i] * qk[i]; }
                rail[c] = acc;
            }
            iterations = 0u;
            loop {
                iterations++;
                sol = car_solve(s, rail, car_diag, car_rhs);
                var diff2 = real(0.0); var step2 = real(0.0); var norm2 = real(0.0);
                var next: array<real, 4>;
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
                converged = sol.ok && sqrt(diff2) <= TOL_EPS * (sqrt(step2) + TOL_FLOOR * sqrt(norm2));
                if (converged || iterations >= MAX_IT) { break; }
                rail = next;
            }
        }
        // Newmark update.
        var finite_sum = real(0.0);
        for (var i = 0u; i < N; i++) {
            var dq = q1[i] - q[i];
            if (INCREMENTS) { dq = q1[i]; }
            let acc = a0 * dq - a2 * qd[i] - a3 * qdd[i];
            qd[i] = qd[i] + dt * ((real(1.0) - gamma) * qdd[i] + gamma * acc);
            qdd[i] = acc;
            q[i] = q[i] + dq;
            if (!INCREMENTS) { q[i] = q1[i]; }
            finite_sum += q[i];
        }
        let ynew = array<real, 2>(sol.y0, sol.y1);
        for (var k = 0u; k < DOFS; k++) {
            var dy = ynew[k] - y[k];
            if (INCREMENTS) { dy = ynew[k]; }
            let acc = a0 * dy - a2 * yd[k] - a3 * ydd[k];
            yd[k] = yd[k] + dt * ((real(1.0) - gamma) * ydd[k] + gamma * acc);
            ydd[k] = acc;
            y[k] = y[k] + dy;
            if (!INCREMENTS) { y[k] = ynew[k]; }
        }
        for (var c = 0u; c < 4u; c++) { f_old2[c] = f_old[c]; f_old[c] = prev[c]; }

        // Metrics.
        metrics[mo + M_STEPS] += real(1.0);
        metrics[mo + M_ITER_SUM] += real(iterations);
        metrics[mo + M_ITER_MAX] = max(metrics[mo + M_ITER_MAX], real(iterations));
        if (!converged) { metrics[mo + M_UNCONVERGED] += real(1.0); }
        finite_sum += y[0] + y[1] + yd[0] + yd[1];
        // NaN and ±inf fail both comparisons.
        let finite = finite_sum == finite_sum && abs(finite_sum) <= MAX_REAL;
        if (finite) {
            for (var p = 0u; p < NP; p++) {
                metrics[mo + M_MAX_DOWN + p] = max(metrics[mo + M_MAX_DOWN + p], -point_deflection(p));
            }
            var airborne = false;
            for (var c = 0u; c < NC; c++) {
                let compression = -force[c] / par(s, P_WHEELS + c) + real(0.0);
                metrics[mo + M_MIN_FORCE] = min(metrics[mo + M_MIN_FORCE], compression);
                var lost = compression < real(0.0);
                if (UNILATERAL) { lost = !in_contact[c]; }
                if (lost) {
                    airborne = true;
                    if (metrics[mo + M_LOSS_TIME] < real(0.0)) {
                        metrics[mo + M_LOSS_TIME] = time;
                        metrics[mo + M_LOSS_CONTACT] = real(c);
                        metrics[mo + M_LOSS_POSITION] = xc[c];
                    }
                }
            }
            if (UNILATERAL && airborne) { metrics[mo + M_AIRBORNE] += dt; }
            if (DOFS > 0u) {
                metrics[mo + M_MAX_ACCEL] = max(metrics[mo + M_MAX_ACCEL], abs(ydd[0]));
                metrics[mo + M_MAX_DISP] = max(metrics[mo + M_MAX_DISP], abs(y[0] - par(s, P_Y0)));
            }
        } else {
            metrics[mo + M_NONFINITE] = time;
            break;
        }
    }

    // Store the state.
    for (var i = 0u; i < N; i++) {
        state[so + S_Q + i] = q[i]; state[so + S_QD + i] = qd[i]; state[so + S_QDD + i] = qdd[i];
    }
    for (var k = 0u; k < 2u; k++) { state[so + S_Y + k] = y[k]; state[so + S_YD + k] = yd[k]; state[so + S_YDD + k] = ydd[k]; }
    for (var c = 0u; c < 4u; c++) {
        state[so + S_F + c] = force[c]; state[so + S_F1 + c] = f_old[c]; state[so + S_F2 + c] = f_old2[c];
        state[so + S_ACTIVE + c] = select(real(0.0), real(1.0), in_contact[c]);
    }
}
