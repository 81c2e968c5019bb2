// vbisweep: one invocation advances one scenario by up to `chunk.count` Newmark steps,
// with the structure–car coupling solved inside every step. The kernel is the CPU stepper
// stage by stage, one file a stage under the stage's name, joined in this order at build
// time (src/backend/gpu/kernel.rs, `KERNEL_SOURCE`): data (this file: the Model and the
// Data, the buffers and the invocation's state), history_terms, shapes, contact_terms,
// coupling (prescribed_solve, train_solve, iterative_solve, coupled_solve), newmark,
// recurrence (prescribed loads under the exact integrator), metrics, sprung (trains of sprung vehicles, as src/stepper/sprung.rs) and main (the time
// loop). The host fills the placeholders {{…}} once per sweep and kernel variant, so
// sizes, method and contact law are compile-time constants, and every buffer offset comes
// from src/backend/gpu/layout.rs.
//
// Buffers (all `real`, scenario-major with a fixed stride):
//   Model (read-only, shared): model = [Newmark constants][omega n][shape tables per rail]
//                              [point φ np·n], bins = element lookup per rail line
//   Data in:   params,  P_STRIDE reals per scenario (P_* offsets),
//              profile, the track's table per scenario (as src/model/profile.rs reads it)
//   Data:      state,   S_STRIDE reals per scenario (S_*), kept between dispatches
//   Data out:  metrics, M_STRIDE reals per scenario (M_*)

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
// A train of moving axle loads (prescribed forces, any number of axles, from the model
// buffer's train table) instead of the car.
const TRAIN: bool = {{TRAIN}};
// Prescribed loads (those trains, or the car's prescribed forces: DOFS = 0) under the
// exact integrator (recurrence): each mode's exact step, the loads from a position table
// in the model buffer.
const EXACT: bool = {{EXACT}};
// A train of sprung vehicles (model::sprung: any number of vehicles, DOFs and wheels)
// instead of the car: the sprung_* functions below, as the CPU's sprung lanes (src/stepper/lockstep/sprung.rs).
const SPRUNG: bool = {{SPRUNG}};
// A track profile (its table per scenario in `profile`); false: the smooth track.
const ROUGH: bool = {{ROUGH}};

{{CONSTS}}
// Columns of the coupled solve's right-hand sides: one per car DOF, then h.
const XC: u32 = MAX_DOFS + 1u;

struct Chunk {
    first_step: u32,   // 1-based index of the first step of this dispatch
    count: u32,
    scenarios: u32,
    probe: u32,        // the trip count of loops_intact's loop (2)
    profile_stride: u32, // reals of each scenario's profile table
    pad0: u32,
    pad1: u32,
    pad2: u32,
};

// Model
@group(0) @binding(0) var<storage, read> model: array<real>;
@group(0) @binding(1) var<storage, read> bins: array<u32>;
// Data in
@group(0) @binding(2) var<storage, read> params: array<real>;
// Data (state between dispatches) and Data out
@group(0) @binding(3) var<storage, read_write> state: array<real>;
@group(0) @binding(4) var<storage, read_write> metrics: array<real>;
@group(0) @binding(5) var<uniform> chunk: Chunk;
// Data in: each scenario's profile table, [r, r′] per node per rail line
// (chunk.profile_stride reals per scenario; P_PROF_* describe it).
@group(0) @binding(6) var<storage, read> profile: array<real>;

// The scenario's state (loaded from and stored to `state`).
var<private> q: array<real, N>;
var<private> qd: array<real, N>;
var<private> qdd: array<real, N>;
var<private> y: array<real, MAX_DOFS>;
var<private> yd: array<real, MAX_DOFS>;
var<private> ydd: array<real, MAX_DOFS>;
var<private> force: array<real, MAX_CONTACTS>;     // contact forces on the structure
var<private> f_old: array<real, MAX_CONTACTS>;     // … one and two steps back
var<private> f_old2: array<real, MAX_CONTACTS>;
var<private> in_contact: array<bool, MAX_CONTACTS>;
// The scenario's constants.
var<private> dinv: array<real, N>;                 // 1 / (ω² + a0 + a1 2ζω)
var<private> cmodal: array<real, N>;               // 2ζω
var<private> g: array<real, MAX_CONTACTS>;         // k + a1 c per contact
var<private> car_diag: array<real, MAX_DOFS>;      // a0 M (padded DOFs 1)
// The step's terms.
var<private> vq: array<real, N>;
var<private> rq: array<real, N>;
var<private> vy: array<real, MAX_DOFS>;
var<private> car_rhs: array<real, MAX_DOFS>;
var<private> xc: array<real, MAX_CONTACTS>;
var<private> r: array<real, MAX_CONTACTS>;
var<private> phi: array<real, NC_N>;
var<private> dphi_x: array<real, NC_N>;   // slopes dφ/dx
var<private> psi: array<real, NC_N>;
var<private> u: array<real, N>;           // D⁻¹ rq
var<private> dph: array<real, NC_N>;      // D⁻¹ φ_c
var<private> q1: array<real, N>;
var<private> qk: array<real, N>;
// The moments' static correction (beam models, NM mid-spans): the residuals R_j(x_c) per
// contact, and the step's correction Σ_c F_c R_j of each moment row.
var<private> residual: array<real, NC_NM>;
var<private> mcorr: array<real, NM1>;

// The coupling's answer for one step (q1 is written in place).
struct Solution { y0: real, y1: real, y2: real, iterations: u32, converged: bool, };

fn par(s: u32, k: u32) -> real { return params[s * P_STRIDE + k]; }
fn lever(s: u32, c: u32, k: u32) -> real { return par(s, P_LEVER + MAX_DOFS * c + k); }
fn lever_dot(s: u32, c: u32, a: real, b: real, d: real) -> real {
    return lever(s, c, 0u) * a + lever(s, c, 1u) * b + lever(s, c, 2u) * d;
}

// Newmark constants: dt, γ, a0 … a5.
fn nm(k: u32) -> real { return model[NEWMARK + k]; }

fn load_state(so: u32) {
    for (var i = 0u; i < N; i++) {
        q[i] = state[so + S_Q + i]; qd[i] = state[so + S_QD + i]; qdd[i] = state[so + S_QDD + i];
    }
    for (var k = 0u; k < MAX_DOFS; k++) {
        y[k] = state[so + S_Y + k]; yd[k] = state[so + S_YD + k]; ydd[k] = state[so + S_YDD + k];
    }
    for (var c = 0u; c < MAX_CONTACTS; c++) {
        force[c] = state[so + S_F + c]; f_old[c] = state[so + S_F1 + c]; f_old2[c] = state[so + S_F2 + c];
        in_contact[c] = state[so + S_ACTIVE + c] > real(0.5);
    }
}

fn store_state(so: u32) {
    for (var i = 0u; i < N; i++) {
        state[so + S_Q + i] = q[i]; state[so + S_QD + i] = qd[i]; state[so + S_QDD + i] = qdd[i];
    }
    for (var k = 0u; k < MAX_DOFS; k++) {
        state[so + S_Y + k] = y[k]; state[so + S_YD + k] = yd[k]; state[so + S_YDD + k] = ydd[k];
    }
    for (var c = 0u; c < MAX_CONTACTS; c++) {
        state[so + S_F + c] = force[c]; state[so + S_F1 + c] = f_old[c]; state[so + S_F2 + c] = f_old2[c];
        state[so + S_ACTIVE + c] = select(real(0.0), real(1.0), in_contact[c]);
    }
}

// The scenario's constants: modal damping, the diagonal of the modal Newmark system, the
// contact terms g_c and the car's effective mass.
fn prepare_scenario(s: u32) {
    let zeta = par(s, P_ZETA);
    for (var i = 0u; i < N; i++) {
        let w = model[OMEGA + i];
        cmodal[i] = real(2.0) * zeta * w;
        dinv[i] = real(1.0) / (w * w + nm(2u) + nm(3u) * cmodal[i]);
    }
    for (var c = 0u; c < NC; c++) { g[c] = par(s, P_STIFF + c) + nm(3u) * par(s, P_DAMP + c); }
    for (var k = 0u; k < MAX_DOFS; k++) { car_diag[k] = real(1.0); }
    for (var k = 0u; k < DOFS; k++) { car_diag[k] = nm(2u) * par(s, P_MASS + k); }
}
