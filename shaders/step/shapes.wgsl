// The mode shapes and the moments' residual rows at each contact
// (src/model/modal_model/hermite.rs).

// Hermite shapes of all modes at x on rail line `rail` into phi/dphi_x at contact c.
fn eval_shapes(c: u32, x: real, rail: u32) {
    let nodes = u32(model[RAIL_NODES + rail]);
    let xo = u32(model[RAIL_X_OFF + rail]);
    let x0 = model[xo];
    let x1 = model[xo + nodes - 1u];
    if (!(x >= x0 && x <= x1)) {
        for (var i = 0u; i < N; i++) { phi[c * N + i] = real(0.0); dphi_x[c * N + i] = real(0.0); }
        for (var j = 0u; j < NM; j++) { residual[c * NM + j] = real(0.0); }
        return;
    }
    // Element lookup as ElementIndex::element: bins, then a short forward scan.
    let bo = u32(model[RAIL_BIN_OFF + rail]);
    let bin_count = u32(model[RAIL_BINS + rail]);
    let inv_w = model[RAIL_BIN_INV + rail];
    let b = min(u32(max((x - x0) * inv_w, real(0.0))), bin_count - 1u);
    var e = bins[bo + b];
    let last = nodes - 2u;
    while (e < last && x > model[xo + e + 1u]) { e++; }
    let xa = model[xo + e];
    let h = model[xo + e + 1u] - xa;
    let t = (x - xa) / h;
    let t2 = t * t;
    let t3 = t2 * t;
    let n1 = real(1.0) - real(3.0) * t2 + real(2.0) * t3;
    let n2 = h * (t - real(2.0) * t2 + t3);
    let n3 = real(3.0) * t2 - real(2.0) * t3;
    let n4 = h * (t3 - t2);
    let d1 = (real(6.0) * t2 - real(6.0) * t) / h;
    let d2 = real(1.0) - real(4.0) * t + real(3.0) * t2;
    let d3 = (real(6.0) * t - real(6.0) * t2) / h;
    let d4 = real(3.0) * t2 - real(2.0) * t;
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
    // The load effects' residuals R_j = R̃_j + κ_j|x − s_j| + σ_j sgn(x − s_j), R̃_j on
    // line 0's nodes (the CPU's InfluenceColumns).
    if (rail == 0u) {
        for (var j = 0u; j < NM; j++) {
            let sa = model[IL_VAL_OFF + e * NM + j];
            let sb = model[IL_VAL_OFF + (e + 1u) * NM + j];
            let ta = model[IL_SLOPE_OFF + e * NM + j];
            let tb = model[IL_SLOPE_OFF + (e + 1u) * NM + j];
            let d = x - model[IL_SECTIONS + j];
            residual[c * NM + j] = n1 * sa + n2 * ta + n3 * sb + n4 * tb + model[IL_KINK + j] * abs(d) + model[IL_STEP + j] * sign(d);
        }
    }
}

// The static (mode-acceleration) correction of the mid-span moments, as the CPU's
// correct_moments: the retained modes miss the quasi-static moment of the others, which the
// exact influence lines restore; moments_add adds F_c R_j(x_c) (its residuals at residual[lb..]).
fn moments_clear() {
    for (var j = 0u; j < NM; j++) { mcorr[j] = real(0.0); }
}
fn moments_add(lb: u32, f: real) {
    for (var j = 0u; j < NM; j++) { mcorr[j] += f * residual[lb + j]; }
}
