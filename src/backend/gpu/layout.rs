//! The GPU buffers' layouts, each generated from one table: the host fills and reads the
//! buffers through these offsets, and the kernel receives the same numbers as WGSL
//! constants (`P_SPEED`, `S_Q`, `M_MIN_FORCE`, … and the strides `P_STRIDE`, `S_STRIDE`,
//! `M_STRIDE`), so neither side numbers anything by hand. `tests/it/gpu_layout.rs` checks
//! with naga that the kernel sees exactly these values.

use crate::model::vehicle::{MAX_CONTACTS, MAX_DOFS};

/// Declares a layout: a struct of field offsets, laid out in table order, whose lengths may
/// depend on the constructor's arguments, and the WGSL constants it emits.
macro_rules! layout {
    (
        $(#[$doc:meta])*
        $name:ident($($arg:ident),*) as $prefix:literal {
            $($(#[$fdoc:meta])* $field:ident: $len:expr),* $(,)?
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct $name {
            $($(#[$fdoc])* pub $field: usize,)*
            /// Reals per scenario.
            pub stride: usize,
        }

        impl $name {
            #[allow(unused_variables, unused_assignments, clippy::new_without_default)]
            pub fn new($($arg: usize),*) -> $name {
                let mut at = 0;
                $(let $field = at; at += $len;)*
                $name { $($field,)* stride: at }
            }

            /// `PREFIX_FIELD` = offset for every field, and `PREFIX_STRIDE`.
            pub fn constants(&self) -> Vec<(String, usize)> {
                let mut v = vec![
                    $((format!("{}_{}", $prefix, stringify!($field).to_uppercase()), self.$field),)*
                ];
                v.push((format!("{}_STRIDE", $prefix), self.stride));
                v
            }
        }
    };
}

/// The sizes of a sprung-vehicle kernel's arrays, from its scenarios' trains (all 0 for
/// the single car and for moving-force trains: their fields then take no room).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SprungDims {
    /// Vehicles of the train.
    pub vehicles: usize,
    /// Its wheels (contacts) and DOFs.
    pub wheels: usize,
    pub dofs: usize,
    /// The most DOFs and wheels of one vehicle (the padded block sizes).
    pub vehicle_dofs: usize,
    pub vehicle_wheels: usize,
    /// The most wheels on the structure at once (the coupled system's size).
    pub on_structure: usize,
}

impl SprungDims {
    /// The elementwise maximum: one kernel serves both.
    pub fn max(self, o: SprungDims) -> SprungDims {
        SprungDims {
            vehicles: self.vehicles.max(o.vehicles),
            wheels: self.wheels.max(o.wheels),
            dofs: self.dofs.max(o.dofs),
            vehicle_dofs: self.vehicle_dofs.max(o.vehicle_dofs),
            vehicle_wheels: self.vehicle_wheels.max(o.vehicle_wheels),
            on_structure: self.on_structure.max(o.on_structure),
        }
    }
}

layout! {
    /// Per-scenario parameters (read-only). The `sv_*` (per vehicle, sv = vehicles) and
    /// `sw_*` (per wheel, sc = wheels) fields hold a sprung train and what the CPU's
    /// sprung stepper derives from it once per scenario (Â⁻¹, a_c = Â⁻¹ l_c, H), each
    /// vehicle block padded to vd DOFs and vc wheels.
    ParamLayout(sv, sc, sd, vd, vc, nr) as "P" {
        speed: 1,
        zeta: 1,
        steps: 1,
        wheel_load: 1,
        /// Heave of the car at t = 0.
        y0: 1,
        mass: MAX_DOFS,
        gravity: MAX_DOFS,
        offset: MAX_CONTACTS,
        rail: MAX_CONTACTS,
        /// lever[c][k] at lever + MAX_DOFS·c + k.
        lever: MAX_CONTACTS * MAX_DOFS,
        stiff: MAX_CONTACTS,
        damp: MAX_CONTACTS,
        wheels: MAX_CONTACTS,
        prescribed: MAX_CONTACTS,
        /// `model = "train"`: the train's index in the model buffer's train table.
        train: 1,
        /// The exact integrator: each mode's recurrence (`stepper::recurrence`), a, b, c, d,
        /// a_v, b_v, c_v, d_v for mode i at recurrence + 8 i (nr = 8 N; 0 under Newmark).
        recurrence: nr,
        /// Sprung trains: vehicles and wheels of this scenario's train.
        sprung_vehicles: 1,
        sprung_wheels: 1,
        /// The profile table (`profile` buffer): first node's x, node spacing, nodes per
        /// rail line (0: smooth), lines.
        prof_x0: 1,
        prof_h: 1,
        prof_nodes: 1,
        prof_lines: 1,
        sv_first_dof: sv,
        sv_dofs: sv,
        sv_first_wheel: sv,
        sv_wheels: sv,
        /// Â_v⁻¹, C_v and K_v, vd × vd each, row-major.
        sv_inverse: sv * vd * vd,
        sv_damping: sv * vd * vd,
        sv_stiffness: sv * vd * vd,
        /// Diagonal of M.
        sd_mass: sd,
        sw_offset: sc,
        sw_rail: sc,
        sw_stiff: sc,
        sw_damp: sc,
        /// g_c = k_c + a1 c_c.
        sw_g: sc,
        sw_wheels: sc,
        /// The wheel's static load, k_c l_c·y_eq (upward on the structure).
        sw_static: sc,
        /// The vehicle the wheel belongs to.
        sw_owner: sc,
        /// lever_c and a_c over the vehicle's DOFs (vd each); H_cd over its wheels (vc).
        sw_lever: sc * vd,
        sw_a: sc * vd,
        sw_h: sc * vc,
    }
}

layout! {
    /// Per-scenario state, kept on the GPU between dispatches; the `sd_`/`sw_` fields are
    /// a sprung train's (sd DOFs, sc wheels, mm of them on the structure at most) and its
    /// step's work arrays.
    StateLayout(n, sd, sc, mm, nm) as "S" {
        q: n,
        qd: n,
        qdd: n,
        y: MAX_DOFS,
        yd: MAX_DOFS,
        ydd: MAX_DOFS,
        /// Contact forces of the last three steps (the iterative predictor's history).
        f: MAX_CONTACTS,
        f1: MAX_CONTACTS,
        f2: MAX_CONTACTS,
        active: MAX_CONTACTS,
        /// y − y_eq (from the static equilibrium on rigid ground), ẏ, ÿ.
        sd_y: sd,
        sd_yd: sd,
        sd_ydd: sd,
        /// The step's y0_v (then y1), velocity history and right-hand side.
        sd_y0: sd,
        sd_vy: sd,
        sd_rhs: sd,
        /// Wheel forces of the last three steps.
        sw_f: sc,
        sw_f1: sc,
        sw_f2: sc,
        /// r_c, f0_c and the rail terms z_c.
        sw_r: sc,
        sw_f0: sc,
        sw_z: sc,
        /// The moments' residuals R_j (nm each), ψ_c and D⁻¹φ_c (n each) of the wheels on
        /// the structure.
        sw_residual: sc * nm,
        sw_psi: sc * n,
        sw_dinv_phi: sc * n,
        /// The coupled system: P and I + P − P H (mm × mm), its right-hand side.
        sm_p: mm * mm,
        sm_sys: mm * mm,
        sm_b: mm,
    }
}

layout! {
    /// Per-scenario metrics, read back at the end.
    MetricLayout(np) as "M" {
        min_force: 1,
        loss_time: 1,
        loss_contact: 1,
        loss_position: 1,
        airborne: 1,
        max_accel: 1,
        max_disp: 1,
        steps: 1,
        iter_sum: 1,
        iter_max: 1,
        unconverged: 1,
        nonfinite: 1,
        /// 1 when a loop of the kernel was cut short (lavapipe's loop limit).
        truncated: 1,
        max_down: np,
        /// Max |acceleration| at each tracked point.
        max_deck_accel: np,
    }
}

/// The three layouts of one sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layouts {
    pub params: ParamLayout,
    pub state: StateLayout,
    pub metrics: MetricLayout,
    pub sprung: SprungDims,
}

impl Layouts {
    /// For `n` modes, `np` tracked points (`nm` of them moments), a sprung train of
    /// `sprung`'s sizes, and trains of axle loads under the `exact` integrator or not.
    pub fn new(n: usize, np: usize, nm: usize, sprung: SprungDims, exact: bool) -> Layouts {
        let d = sprung;
        Layouts {
            params: ParamLayout::new(
                d.vehicles,
                d.wheels,
                d.dofs,
                d.vehicle_dofs,
                d.vehicle_wheels,
                if exact { 8 * n } else { 0 },
            ),
            state: StateLayout::new(n, d.dofs, d.wheels, d.on_structure, nm),
            metrics: MetricLayout::new(np),
            sprung,
        }
    }

    /// Every constant the kernel is given about the buffers' layout.
    pub fn constants(&self) -> Vec<(String, usize)> {
        let mut v = self.params.constants();
        v.extend(self.state.constants());
        v.extend(self.metrics.constants());
        v.push(("MAX_CONTACTS".into(), MAX_CONTACTS));
        v.push(("MAX_DOFS".into(), MAX_DOFS));
        let d = &self.sprung;
        v.push(("SV".into(), d.vehicles));
        v.push(("SC".into(), d.wheels));
        v.push(("VD".into(), d.vehicle_dofs));
        v.push(("VC".into(), d.vehicle_wheels));
        v.push(("MM".into(), d.on_structure));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_follow_each_other_in_table_order() {
        let s = StateLayout::new(8, 0, 0, 0, 0);
        assert_eq!((s.q, s.qd, s.qdd, s.y), (0, 8, 16, 24));
        assert_eq!(s.stride, 24 + 3 * MAX_DOFS + 4 * MAX_CONTACTS);
        let p = ParamLayout::new(0, 0, 0, 0, 0, 0);
        assert_eq!(p.mass, 5);
        assert_eq!(p.lever + MAX_CONTACTS * MAX_DOFS, p.stiff);
        let m = MetricLayout::new(6);
        assert_eq!((m.max_down, m.max_deck_accel, m.stride), (13, 19, 25));
        let names: Vec<String> = m.constants().into_iter().map(|c| c.0).collect();
        assert_eq!(names[0], "M_MIN_FORCE");
        assert_eq!(names.last().unwrap(), "M_STRIDE");
    }
}
