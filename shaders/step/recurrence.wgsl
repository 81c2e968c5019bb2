// Prescribed loads under the exact integrator (src/stepper/recurrence.rs and the CPU's
// exact train lanes, src/stepper/lockstep/train.rs): the step's modal loads and the effects'
// corrections from a position table at s = v t, then each mode's exact step for a load
// linear over it.

// The modes' loads at the start of the step.
var<private> pload: array<real, N>;
// The step's row of the table: the modes' loads (the effects' corrections go to mcorr).
var<private> prow: array<real, N>;

// Prescribed loads at `front` through the scenario's taps (model::train::Taps): a train
// (NC = 0) reads its own table once at its front; a moving force reads the unit force's
// once a contact, at the contact's offset, scaled by its prescribed force (and moves its
// contacts, which the metrics record).
fn position_row(s: u32, front: real) {
    if (NC == 0u) {
        position_tap(s, front, real(1.0), true);
    }
    for (var c = 0u; c < NC; c++) {
        xc[c] = front - par(s, P_OFFSET + c);
        position_tap(s, xc[c], par(s, P_PRESCRIBED + c), c == 0u);
    }
}

// weight × the table at `at` (PositionLoad::interpolate: linear between nodes, zero off
// the table), stored (`first`) or added. Table k: [offset, node spacing, nodes] at
// POSITION_TABLE + 3k.
fn position_tap(s: u32, at: real, weight: real, first: bool) {
    let k = u32(par(s, P_TRAIN));
    let base = u32(model[POSITION_TABLE + 3u * k]);
    let ds = model[POSITION_TABLE + 3u * k + 1u];
    let nodes = model[POSITION_TABLE + 3u * k + 2u];
    let u = at / ds;
    let node = floor(u);
    let inside = node >= real(0.0) && node + real(1.0) < nodes;
    let width = N + NM;
    let a = base + u32(max(node, real(0.0))) * width;
    let w = u - node;
    for (var i = 0u; i < N; i++) {
        var v = real(0.0);
        if (inside) { v = model[a + i] + w * (model[a + width + i] - model[a + i]); }
        if (first) { prow[i] = weight * v; } else { prow[i] += weight * v; }
    }
    for (var j = 0u; j < NM; j++) {
        var v = real(0.0);
        if (inside) { v = model[a + N + j] + w * (model[a + width + N + j] - model[a + N + j]); }
        if (first) { mcorr[j] = weight * v; } else { mcorr[j] += weight * v; }
    }
}

// Coefficient c (a, b, c, d, a_v, b_v, c_v, d_v) of mode i's recurrence.
fn recurrence(s: u32, i: u32, c: u32) -> real { return par(s, P_RECURRENCE + 8u * i + c); }

// One step of every mode from the loads pload to prow; returns a sum that is finite iff
// the state is.
fn exact_update(s: u32) -> real {
    let zeta = par(s, P_ZETA);
    var finite_sum = real(0.0);
    for (var i = 0u; i < N; i++) {
        let p0 = pload[i];
        let p1 = prow[i];
        let q1 = recurrence(s, i, 0u) * q[i] + recurrence(s, i, 1u) * qd[i]
            + recurrence(s, i, 2u) * p0 + recurrence(s, i, 3u) * p1;
        let v1 = recurrence(s, i, 4u) * q[i] + recurrence(s, i, 5u) * qd[i]
            + recurrence(s, i, 6u) * p0 + recurrence(s, i, 7u) * p1;
        let w = model[OMEGA + i];
        q[i] = q1;
        qd[i] = v1;
        qdd[i] = p1 - real(2.0) * zeta * w * v1 - w * w * q1;
        pload[i] = p1;
        finite_sum += q1;
    }
    return finite_sum;
}

// The loads at the start of this chunk's first step (its previous step's end).
fn exact_start(s: u32, time: real) {
    position_row(s, par(s, P_SPEED) * time);
    for (var i = 0u; i < N; i++) { pload[i] = prow[i]; }
}
