// The entry point: one invocation steps one scenario through the chunk's steps, as the
// CPU stepper's time loop does.

// Mesa's software driver (lavapipe, gallivm) ends every loop of an invocation, silently,
// once its loops have run 65535 iterations in all. A loop of chunk.probe iterations that
// runs fewer tells the host (M_TRUNCATED), which reruns the batch in shorter dispatches:
// a truncated step never passes for a result. Hardware GPUs have no such limit.
fn loops_intact(mo: u32) -> bool {
    var n = 0u;
    for (var i = 0u; i < chunk.probe; i++) { n++; }
    if (n != chunk.probe) {
        metrics[mo + M_TRUNCATED] = real(1.0);
        return false;
    }
    return true;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = gid.x;
    if (s >= chunk.scenarios) { return; }
    let so = s * S_STRIDE;
    let mo = s * M_STRIDE;
    let steps = u32(par(s, P_STEPS));
    if (chunk.first_step > steps || metrics[mo + M_NONFINITE] >= real(0.0)) { return; }

    load_state(so);
    prepare_scenario(s);
    train_lo = 0u;
    sp_lo = 0u; sp_hi = 0u; sp_entered = 0u;
    let end = min(steps, chunk.first_step + chunk.count - 1u);
    if (EXACT) { exact_start(s, real(chunk.first_step - 1u) * nm(0u)); }
    for (var step = chunk.first_step; step <= end; step++) {
        if (!loops_intact(mo)) { break; }
        let time = real(step) * nm(0u);
        if (EXACT) {
            position_row(s, par(s, P_SPEED) * time);
            let finite_sum = exact_update(s);
            let sol = Solution(real(0.0), real(0.0), real(0.0), 1u, true);
            if (!record_metrics(s, mo, time, sol, finite_sum)) { break; }
            continue;
        }
        history_terms(s);
        let prev = force;
        var sol: Solution;
        if (SPRUNG) {
            sprung_window(s, par(s, P_SPEED) * time);
            prepare_modal();
            sprung_history(s, so);
            sprung_wheel_terms(s, so, par(s, P_SPEED) * time);
            sprung_vehicles(s, so);
            if (COUPLED) {
                sol = Solution(real(0.0), real(0.0), real(0.0), 1u, sprung_coupled(s, so));
            } else {
                sol = sprung_iterative(s, so);
            }
            sprung_forces(s, so);
            let finite_sum = newmark_update(sol) + sprung_update(so);
            if (!sprung_record(s, so, mo, time, sol, finite_sum)) { break; }
            continue;
        }
        if (TRAIN) {
            sol = train_solve(s, time);
            let finite_sum = newmark_update(sol);
            if (!record_metrics(s, mo, time, sol, finite_sum)) { break; }
            continue;
        }
        contact_terms(s, time);
        prepare_modal();
        if (DOFS == 0u) {
            sol = prescribed_solve(s);
        } else if (COUPLED) {
            sol = coupled_solve(s);
        } else {
            sol = iterative_solve(s, prev);
        }
        let finite_sum = newmark_update(sol);
        f_old2 = f_old;
        f_old = prev;
        moments_clear();
        for (var c = 0u; c < NC; c++) { moments_add(c * NM, force[c]); }
        if (!record_metrics(s, mo, time, sol, finite_sum)) { break; }
    }
    loops_intact(mo);
    store_state(so);
}
