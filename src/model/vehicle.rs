//! Vehicle models reduced to the one form the steppers use.
//!
//! Every vehicle is a small linear system with at most [`MAX_DOFS`] degrees of freedom
//! y (heave z at the centre of gravity, pitch θ nose-up, and optionally roll φ about the
//! x axis, positive lifting the +y side) and at most [`MAX_CONTACTS`]
//! contact springs. Contact c sits a distance `offset[c]` behind the front axle on rail
//! line `rail[c]`; the car's vertical displacement there is `lever[c] · y`. The spring's
//! elongation is e_c = lever[c]·y − w_c and the force it puts on the structure is
//! F_c = k_c e_c + c_c ė_c (upward positive); the contact (compression) force is −F_c.
//!
//! Wheels that stand at the same x on the same rail line (the left and right wheel of an
//! axle on a one-line beam model) are lumped into one contact of `wheels[c]` springs: the
//! two springs see the same elongation, so the lumped spring is exact and halves the work.

use crate::lanes::Lanes;

/// Largest number of vehicle degrees of freedom (heave, pitch, roll).
pub const MAX_DOFS: usize = 3;
/// Largest number of contacts (two axles on two rail lines).
pub const MAX_CONTACTS: usize = 4;

/// Which vehicle model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    /// Constant downward force(s), no dynamics.
    Force,
    /// One bouncing mass on one spring (and optional damper).
    Oscillator,
    /// Rigid body in heave and pitch on two axles.
    RigidCar,
    /// A train of moving axle loads (HSLM-A or a user's file): prescribed forces, any
    /// number of axles; the stepper takes its forces from the sweep's trains.
    Train,
    /// Sprung and unsprung mass, suspension spring and damper, one wheel (`model::sprung`).
    QuarterCar,
    /// A two-axle vehicle in heave and pitch with an unsprung mass and suspension per axle.
    HalfCar,
    /// Car body and two bogies in heave and pitch, four wheelsets, primary and secondary
    /// suspension.
    RailVehicle,
    /// A train of different vehicles from a file (`car.consist`): each member one of the
    /// above but `force` and `train`.
    Consist,
}

impl VehicleKind {
    /// The members with a suspension (stepped by the sprung stepper, CPU only).
    pub fn is_sprung(self) -> bool {
        matches!(
            self,
            VehicleKind::QuarterCar | VehicleKind::HalfCar | VehicleKind::RailVehicle
        )
    }

    pub fn as_str(self) -> &'static str {
        match self {
            VehicleKind::Force => "force",
            VehicleKind::Oscillator => "oscillator",
            VehicleKind::RigidCar => "rigid_car",
            VehicleKind::Train => "train",
            VehicleKind::QuarterCar => "quarter_car",
            VehicleKind::HalfCar => "half_car",
            VehicleKind::RailVehicle => "rail_vehicle",
            VehicleKind::Consist => "consist",
        }
    }
}

/// The suspension of the sprung members and the train they form (`[car.suspension]`,
/// `car.vehicles`, `car.vehicle_spacing`, `car.consist`); zeros where a member has no such
/// part.
#[derive(Debug, Clone, Copy)]
pub struct SprungParams {
    /// Quarter and half car: the unsprung mass of a wheel; rail vehicle: of a wheelset (kg).
    pub unsprung_mass: f64,
    /// Quarter and half car: the suspension of a wheel; rail vehicle: the primary
    /// suspension of a wheelset (N/m, N·s/m).
    pub stiffness: f64,
    pub damping: f64,
    /// Rail vehicle: bogie mass (kg) and pitch inertia (kg·m²), the distance between the
    /// bogie centres (m), the secondary suspension of a bogie (N/m, N·s/m).
    pub bogie_mass: f64,
    pub bogie_pitch_inertia: f64,
    pub bogie_spacing: f64,
    pub secondary_stiffness: f64,
    pub secondary_damping: f64,
    /// Identical vehicles in the train (1: a single vehicle) and the distance between the
    /// front axles of neighbours (m).
    pub vehicles: usize,
    pub vehicle_spacing: f64,
    /// `model = "consist"`: its members, each with its front axle's distance behind the
    /// first vehicle's (m), in order (read once per sweep, kept for the run).
    pub consist: &'static [(f64, VehicleParams)],
}

impl SprungParams {
    /// No suspension, one vehicle.
    pub const NONE: SprungParams = SprungParams {
        unsprung_mass: 0.0,
        stiffness: 0.0,
        damping: 0.0,
        bogie_mass: 0.0,
        bogie_pitch_inertia: 0.0,
        bogie_spacing: 0.0,
        secondary_stiffness: 0.0,
        secondary_damping: 0.0,
        vehicles: 1,
        vehicle_spacing: 0.0,
        consist: &[],
    };
}

/// How the pitch inertia follows a varied car mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PitchInertiaScaling {
    /// I scales with the mass (constant radius of gyration): the default.
    RadiusOfGyration,
    /// I stays as given.
    Fixed,
}

/// Contact law between a wheel and its rail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactLaw {
    /// Linear spring in tension and compression; tension is flagged as loss of contact.
    Bilateral,
    /// Compression only: the wheel can lift off and land again.
    Unilateral,
}

/// The physical parameters of one scenario's vehicle.
#[derive(Debug, Clone, Copy)]
pub struct VehicleParams {
    pub kind: VehicleKind,
    /// Total mass m (kg).
    pub mass: f64,
    /// Pitch inertia about the CG (kg·m²); rigid car only.
    pub pitch_inertia: f64,
    /// Axle spacing s (m): rigid car; a force model with s > 0 has two axles.
    pub axle_spacing: f64,
    /// Stiffness of one wheel's contact spring (N/m); not used by the force model.
    pub contact_stiffness: f64,
    /// Viscous damper beside each contact spring (N·s/m).
    pub contact_damping: f64,
    /// Roll inertia about the CG's longitudinal axis (kg·m²); 0: no roll DOF. Rigid car on
    /// a structure with two rail lines only.
    pub roll_inertia: f64,
    /// Lateral position of the CG from the track centre (m, +y toward the second rail
    /// line); needs the roll DOF.
    pub lateral_offset: f64,
    /// Gravitational acceleration (m/s²).
    pub gravity: f64,
    /// Suspension and train of the sprung members.
    pub sprung: SprungParams,
}

impl VehicleParams {
    /// Whether the sprung stepper runs this vehicle: a member with a suspension, or a train
    /// of several rigid cars or oscillators.
    pub fn needs_sprung_stepper(&self) -> bool {
        self.kind.is_sprung()
            || self.kind == VehicleKind::Consist
            || (self.sprung.vehicles > 1
                && matches!(self.kind, VehicleKind::RigidCar | VehicleKind::Oscillator))
    }
}

/// The vehicle as the steppers see it: plain arrays, padded to the maximum sizes.
#[derive(Debug, Clone, Copy)]
pub struct Car {
    /// Number of degrees of freedom (0 for the force model).
    pub dofs: usize,
    /// Diagonal of the mass matrix (padded entries are 1 so the padded system stays regular).
    pub mass: [f64; MAX_DOFS],
    /// Gravity load on the DOFs: −M g e.
    pub gravity_load: [f64; MAX_DOFS],
    pub contacts: usize,
    /// Distance of each contact behind the front axle (m).
    pub offset: [f64; MAX_CONTACTS],
    /// Rail line of each contact.
    pub rail: [usize; MAX_CONTACTS],
    /// Car displacement at contact c = lever[c] · y.
    pub lever: [[f64; MAX_DOFS]; MAX_CONTACTS],
    /// Lumped spring stiffness (wheels · k).
    pub stiffness: [f64; MAX_CONTACTS],
    /// Lumped damper (wheels · c).
    pub damping: [f64; MAX_CONTACTS],
    /// Wheels lumped into each contact (the wheel force is F_c / wheels).
    pub wheels: [f64; MAX_CONTACTS],
    /// Force model only: the constant force on the structure (upward positive).
    pub prescribed_force: [f64; MAX_CONTACTS],
    /// Static load of one wheel, m g / (number of wheels) (N).
    pub static_wheel_load: f64,
}

/// The car at t = 0 ([`Car::start`]): its DOFs, its contacts' positions and forces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarStart {
    pub y: [f64; MAX_DOFS],
    pub x: [f64; MAX_CONTACTS],
    pub force: [f64; MAX_CONTACTS],
}

/// l · y of a contact's lever and the car's DOFs.
#[inline(always)]
pub fn lever_dot(l: &[f64; MAX_DOFS], y: &[f64; MAX_DOFS]) -> f64 {
    l[0] * y[0] + l[1] * y[1] + l[2] * y[2]
}

impl Car {
    /// Builds the stepper's car for a structure with rail lines at lateral positions
    /// `rails` (one line for a beam). A rigid car puts one wheel of each axle on each of
    /// the first two lines (left on the first, right on the second); on a one-line model
    /// both wheels of an axle stand on that line and are lumped. With a roll DOF the
    /// wheel's lever gains (y_line − y_CG), y_CG = track centre + lateral offset.
    pub fn new(p: &VehicleParams, rails: &[f64]) -> Car {
        let rail_lines = rails.len();
        let mut car = Car {
            dofs: 0,
            mass: [1.0; MAX_DOFS],
            gravity_load: [0.0; MAX_DOFS],
            contacts: 0,
            offset: [0.0; MAX_CONTACTS],
            rail: [0; MAX_CONTACTS],
            lever: [[0.0; MAX_DOFS]; MAX_CONTACTS],
            stiffness: [0.0; MAX_CONTACTS],
            damping: [0.0; MAX_CONTACTS],
            wheels: [1.0; MAX_CONTACTS],
            prescribed_force: [0.0; MAX_CONTACTS],
            static_wheel_load: 0.0,
        };
        let weight = p.mass * p.gravity;
        // Axles: (offset behind the front axle, lever row).
        let (axles, wheels_per_axle): (Vec<(f64, [f64; MAX_DOFS])>, usize) = match p.kind {
            VehicleKind::Force if p.axle_spacing > 0.0 => {
                (vec![(0.0, [0.0; 3]), (p.axle_spacing, [0.0; 3])], 1)
            }
            VehicleKind::Force => (vec![(0.0, [0.0; 3])], 1),
            // A train's axles live in its `TrainLoads`, a sprung member's in its
            // `SprungTrain`: not in the ≤ 4-contact car.
            VehicleKind::Train
            | VehicleKind::QuarterCar
            | VehicleKind::HalfCar
            | VehicleKind::RailVehicle
            | VehicleKind::Consist => (vec![], 1),
            VehicleKind::Oscillator => (vec![(0.0, [1.0, 0.0, 0.0])], 1),
            VehicleKind::RigidCar => {
                let h = 0.5 * p.axle_spacing;
                // Front axle at +s/2 (z + θ s/2), rear at −s/2 (z − θ s/2).
                (
                    vec![(0.0, [1.0, h, 0.0]), (p.axle_spacing, [1.0, -h, 0.0])],
                    2,
                )
            }
        };
        let roll = p.kind == VehicleKind::RigidCar && p.roll_inertia > 0.0 && rail_lines >= 2;
        let centre = if rail_lines >= 2 {
            0.5 * (rails[0] + rails[1]) + p.lateral_offset
        } else {
            0.0
        };
        // Wheels of one axle: one per rail line when there are enough lines, else lumped.
        let lines = if wheels_per_axle > 1 {
            rail_lines.min(wheels_per_axle)
        } else {
            1
        };
        let lumped = (wheels_per_axle / lines) as f64;
        let total_wheels = (axles.len() * wheels_per_axle) as f64;
        for (offset, lever) in &axles {
            for line in 0..lines {
                let c = car.contacts;
                car.offset[c] = *offset;
                car.rail[c] = line;
                car.lever[c] = *lever;
                if roll {
                    car.lever[c][2] = rails[line] - centre;
                }
                car.wheels[c] = lumped;
                car.stiffness[c] = lumped * p.contact_stiffness;
                car.damping[c] = lumped * p.contact_damping;
                car.prescribed_force[c] = -weight * lumped / total_wheels;
                car.contacts += 1;
            }
        }
        // A train has no wheels here: its axle loads are its own (see `stepper::train`).
        car.static_wheel_load = if total_wheels > 0.0 {
            weight / total_wheels
        } else {
            f64::NAN
        };
        match p.kind {
            VehicleKind::Force
            | VehicleKind::Train
            | VehicleKind::QuarterCar
            | VehicleKind::HalfCar
            | VehicleKind::RailVehicle
            | VehicleKind::Consist => {}
            VehicleKind::Oscillator => {
                car.dofs = 1;
                car.mass[0] = p.mass;
                car.gravity_load[0] = -weight;
            }
            // Both axles at one point: pitch is neither loaded nor restrained, so it stays
            // zero; dropping it keeps the car's 2×2 systems from being singular.
            VehicleKind::RigidCar if p.axle_spacing == 0.0 && !roll => {
                car.dofs = 1;
                car.mass[0] = p.mass;
                car.gravity_load[0] = -weight;
            }
            VehicleKind::RigidCar if roll => {
                car.dofs = 3;
                car.mass = [p.mass, p.pitch_inertia, p.roll_inertia];
                car.gravity_load[0] = -weight;
            }
            VehicleKind::RigidCar => {
                car.dofs = 2;
                car.mass = [p.mass, p.pitch_inertia, 1.0];
                car.gravity_load[0] = -weight;
            }
        }
        car
    }

    /// Distance from the front contact to the rear one (m).
    pub fn length(&self) -> f64 {
        self.offset[..self.contacts]
            .iter()
            .cloned()
            .fold(0.0, f64::max)
    }

    /// Position of the car's centre (CG, or the middle between the axles) behind the front axle.
    pub fn centre_offset(&self) -> f64 {
        0.5 * self.length()
    }

    /// Stiffness matrix of the car on rigid ground: Σ_c k_c lever_c lever_cᵀ.
    pub fn ground_stiffness(&self) -> [[f64; MAX_DOFS]; MAX_DOFS] {
        let mut k = [[0.0; MAX_DOFS]; MAX_DOFS];
        for c in 0..self.contacts {
            for (a, row) in k.iter_mut().enumerate() {
                for (b, kab) in row.iter_mut().enumerate() {
                    *kab += self.stiffness[c] * self.lever[c][a] * self.lever[c][b];
                }
            }
        }
        k
    }

    /// Natural frequencies (Hz) of the car on rigid ground, ascending by DOF: bounce,
    /// pitch, roll where they decouple (the CG mid-wheelbase and on the track centre),
    /// else the eigenvalues of M⁻¹K in ascending order.
    pub fn rigid_ground_frequencies(&self) -> Vec<f64> {
        let k = self.ground_stiffness();
        let d = self.dofs;
        let hz = |l: f64| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI);
        let coupled = (0..d).any(|a| (0..d).any(|b| a != b && k[a][b] != 0.0));
        if !coupled {
            return (0..d).map(|a| hz(k[a][a] / self.mass[a])).collect();
        }
        // M^-1/2 K M^-1/2 is symmetric: its eigenvalues are those of M⁻¹K.
        let a =
            nalgebra::DMatrix::from_fn(d, d, |i, j| k[i][j] / (self.mass[i] * self.mass[j]).sqrt());
        let mut l: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
        l.sort_by(f64::total_cmp);
        l.into_iter().map(hz).collect()
    }

    /// The car at t = 0 as every engine starts it: in equilibrium on the rigid approach
    /// (none for a prescribed force), each contact at x = −offset carrying its static force
    /// k_c lever_c·y (a force model's: its prescribed force).
    pub fn start(&self) -> CarStart {
        let y = if self.dofs > 0 {
            self.rigid_ground_equilibrium()
        } else {
            [0.0; MAX_DOFS]
        };
        let mut start = CarStart {
            y,
            x: [0.0; MAX_CONTACTS],
            force: [0.0; MAX_CONTACTS],
        };
        for c in 0..self.contacts {
            start.x[c] = -self.offset[c];
            start.force[c] = if self.dofs > 0 {
                self.stiffness[c] * lever_dot(&self.lever[c], &y)
            } else {
                self.prescribed_force[c]
            };
        }
        start
    }

    /// Static equilibrium on rigid ground: (Σ k_c lever_c lever_cᵀ) y = −M g e.
    pub fn rigid_ground_equilibrium(&self) -> [f64; MAX_DOFS] {
        let mut k = self.ground_stiffness();
        for (d, row) in k.iter_mut().enumerate().skip(self.dofs) {
            row[d] = 1.0;
        }
        solve_car(k, self.gravity_load)
    }
}

/// Solves the car's system of `dofs` ≤ 3 DOFs (the padded ones carry identity rows and
/// zero loads, so they stay 0) by Cramer's rule, at its own size: the 2-DOF car (the
/// paper's) pays for a 2×2 solve, not a 3×3 one.
#[inline(always)]
pub fn solve_car_dofs<T: Lanes>(
    dofs: usize,
    a: [[T; MAX_DOFS]; MAX_DOFS],
    b: [T; MAX_DOFS],
) -> [T; MAX_DOFS] {
    CarSolver::new(dofs, a).solve(b)
}

/// Solves the car's 3×3 system (padded DOFs carry identity rows) by Cramer's rule:
/// branch-free and exact enough for the well-conditioned car blocks.
#[inline(always)]
pub fn solve_car<T: Lanes>(a: [[T; MAX_DOFS]; MAX_DOFS], b: [T; MAX_DOFS]) -> [T; MAX_DOFS] {
    CarSolver::new(3, a).solve(b)
}

/// Cramer's rule for the car's matrix split into what depends on the matrix only (the
/// cofactors and determinant, once) and what depends on the load (per solve): an
/// iteration that changes only the load reuses the first part. The operations and their
/// order are those of one whole solve, so a reused factor gives the same bits.
#[derive(Debug, Clone, Copy)]
pub struct CarSolver<T> {
    dofs: usize,
    a: [[T; MAX_DOFS]; MAX_DOFS],
    /// 3 DOFs: the first row's cofactors.
    c0: [T; MAX_DOFS],
    /// 3 DOFs: 1/det (it multiplies); 2 DOFs: det (it divides), as one whole solve has it.
    scale: T,
}

impl<T: Lanes> CarSolver<T> {
    #[inline(always)]
    pub fn new(dofs: usize, a: [[T; MAX_DOFS]; MAX_DOFS]) -> CarSolver<T> {
        if dofs == 3 {
            let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
            let c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
            let c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
            let inv_det = T::ONE / (a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02);
            return CarSolver {
                dofs,
                a,
                c0: [c00, c01, c02],
                scale: inv_det,
            };
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        CarSolver {
            dofs,
            a,
            c0: [T::ZERO; MAX_DOFS],
            scale: det,
        }
    }

    #[inline(always)]
    pub fn solve(&self, b: [T; MAX_DOFS]) -> [T; MAX_DOFS] {
        let a = &self.a;
        if self.dofs == 3 {
            let [c00, c01, c02] = self.c0;
            let x0 = b[0] * c00
                + a[0][1] * (b[2] * a[1][2] - b[1] * a[2][2])
                + a[0][2] * (b[1] * a[2][1] - b[2] * a[1][1]);
            let x1 = a[0][0] * (b[1] * a[2][2] - b[2] * a[1][2])
                + b[0] * c01
                + a[0][2] * (b[2] * a[1][0] - b[1] * a[2][0]);
            let x2 = a[0][0] * (b[2] * a[1][1] - b[1] * a[2][1])
                + a[0][1] * (b[1] * a[2][0] - b[2] * a[1][0])
                + b[0] * c02;
            let inv_det = self.scale;
            return [x0 * inv_det, x1 * inv_det, x2 * inv_det];
        }
        let det = self.scale;
        [
            (b[0] * a[1][1] - a[0][1] * b[1]) / det,
            (a[0][0] * b[1] - a[1][0] * b[0]) / det,
            T::ZERO,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cramer_matches_elimination() {
        let a = [[4.0, 1.0, -2.0], [1.0, 3.0, 0.5], [-2.0, 0.5, 5.0]];
        let b = [1.0, -2.0, 3.0];
        let x = solve_car(a, b);
        for r in 0..3 {
            let ax: f64 = (0..3).map(|c| a[r][c] * x[c]).sum();
            assert!((ax - b[r]).abs() < 1e-14, "row {r}: {ax} vs {}", b[r]);
        }
    }
}
