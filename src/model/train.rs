//! Trains of moving axle loads: the HSLM-A trains of EN 1991-2 and trains of EN 15528
//! reference wagons built in, or a user's train read from a CSV file of axle positions and
//! loads.
//!
//! A train is an ordered list of axles, each at a distance `offset` behind the first axle
//! with a downward load P. On the structure every axle is a prescribed force −P (upward
//! positive); on a model with two rail lines each rail carries −P/2.

use crate::error::InputError;
use crate::model::vehicle::{Car, MAX_CONTACTS};

/// Most axles a train of sprung vehicles may have.
pub const MAX_AXLES: usize = 100;
/// Most axles a train of axle loads may have: only the axles on the structure cost a step,
/// so a long freight train is no dearer than a short one.
pub const MAX_TRAIN_AXLES: usize = 400;

/// One axle: its distance behind the first axle (m) and its load (N, downward positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axle {
    pub offset: f64,
    pub load: f64,
}

/// A train of axle loads.
#[derive(Debug, Clone, PartialEq)]
pub struct Train {
    /// "HSLM-A1" … or the file name as given. Leaked once per train of a sweep, so that the
    /// row's text cells stay `&'static str` (a handful of short strings per run).
    pub name: &'static str,
    /// Axles, front first (offsets non-decreasing, the first 0).
    pub axles: Vec<Axle>,
}

/// The HSLM-A table (EN 1991-2, Table E.4): coaches N, coach length D (m), bogie axle
/// spacing d (m), axle load P (kN).
pub const HSLM_A: [(usize, f64, f64, f64); 10] = [
    (18, 18.0, 2.0, 170.0),
    (17, 19.0, 3.5, 200.0),
    (16, 20.0, 2.0, 180.0),
    (15, 21.0, 3.0, 190.0),
    (14, 22.0, 2.0, 170.0),
    (13, 23.0, 2.0, 180.0),
    (13, 24.0, 2.0, 190.0),
    (12, 25.0, 2.5, 190.0),
    (11, 26.0, 2.0, 210.0),
    (11, 27.0, 2.0, 210.0),
];

/// Power car: axle offsets from its first axle (EN 1991-2 Figure E.7: two bogies of 3 m,
/// their centres 11 m apart).
const POWER_CAR: [f64; 4] = [0.0, 3.0, 14.0, 17.0];
/// From the power car's last axle to the end coach's first axle (Figure E.7).
const COUPLING: f64 = 3.525;

/// EN 15528 line categories: the reference wagon of each (Table A.1) as its axle load (t)
/// and the middle axle spacing (m); every wagon has 1.5 m overhangs and 1.8 m bogie spacings
/// (docs/railway.md gives the sources and the check against each category's mass per metre).
pub const EN15528: [(&str, f64, f64); 12] = [
    ("A", 16.0, 6.20),
    ("B1", 18.0, 7.80),
    ("B2", 18.0, 4.65),
    ("C2", 20.0, 5.90),
    ("C3", 20.0, 4.50),
    ("C4", 20.0, 3.40),
    ("D2", 22.5, 7.45),
    ("D3", 22.5, 5.90),
    ("D4", 22.5, 4.65),
    ("D5", 22.5, 3.62),
    ("E4", 25.0, 5.90),
    ("E5", 25.0, 4.75),
];
/// The reference wagon's overhang beyond its outer axles and its bogie axle spacing (m).
pub const EN15528_OVERHANG: f64 = 1.5;
pub const EN15528_BOGIE: f64 = 1.8;
/// Standard gravity for a wagon's axle mass (t) as a load: 1 t → 9.81 kN.
pub const GRAVITY: f64 = 9.81;

impl Train {
    /// HSLM-A`k` (k = 1 … 10), EN 1991-2 Annex E (Figure E.7, Table E.4): a power car
    /// (axles 0, 3, 14, 17 m), an end coach whose first axle is 3.525 m behind the power
    /// car's last and whose outer bogie has the train's bogie spacing d, N + 1 articulation
    /// bogies (axles d apart) centred D apart from the coupling point c₀ (halfway between the
    /// power car and the end coach), then the mirror image: 2N + 14 axles, each P, first to
    /// last 2·17 + 3.525 + (N + 2)·D.
    pub fn hslm_a(k: usize) -> Option<Train> {
        let &(coaches, d_coach, d_bogie, p_kn) = HSLM_A.get(k.checked_sub(1)?)?;
        let load = p_kn * 1e3;
        let c0 = POWER_CAR[3] + 0.5 * COUPLING;
        let length = 2.0 * c0 + (coaches + 2) as f64 * d_coach;
        // The front half (power car, end coach's outer bogie); the rear is its mirror.
        let end_coach = POWER_CAR[3] + COUPLING;
        let front: Vec<f64> = POWER_CAR
            .iter()
            .copied()
            .chain([end_coach, end_coach + d_bogie])
            .collect();
        let mut x = front.clone();
        for i in 1..=coaches + 1 {
            let centre = c0 + i as f64 * d_coach;
            x.extend([centre - 0.5 * d_bogie, centre + 0.5 * d_bogie]);
        }
        x.extend(front.iter().rev().map(|o| length - o));
        Some(Train {
            name: Box::leak(format!("HSLM-A{k}").into_boxed_str()),
            axles: x.into_iter().map(|offset| Axle { offset, load }).collect(),
        })
    }

    /// `wagons` identical EN 15528 reference wagons of line category `category` ("A", "B1"
    /// … "E5"), coupled buffer to buffer; the first axle at 0 (the leading overhang is not
    /// part of the load). Each axle carries the category's axle load × g.
    pub fn en15528(category: &str, wagons: usize) -> Option<Train> {
        let &(name, tonnes, middle) = EN15528
            .iter()
            .find(|c| c.0.eq_ignore_ascii_case(category))?;
        if wagons == 0 || 4 * wagons > MAX_TRAIN_AXLES {
            return None;
        }
        let load = tonnes * 1e3 * GRAVITY;
        let b = EN15528_BOGIE;
        let wagon = 2.0 * EN15528_OVERHANG + 2.0 * b + middle;
        let local = [0.0, b, b + middle, 2.0 * b + middle];
        let axles = (0..wagons)
            .flat_map(|w| local.map(|o| w as f64 * wagon + o))
            .map(|offset| Axle { offset, load })
            .collect();
        Some(Train {
            name: Box::leak(format!("EN15528-{name} × {wagons}").into_boxed_str()),
            axles,
        })
    }

    /// A built-in train by name, case-insensitive: "HSLM-A1" … "HSLM-A10", or an EN 15528
    /// line category's train of reference wagons, "EN15528-D4 × 20" (also "x" or "*" for
    /// the ×, spaces optional).
    pub fn builtin(name: &str) -> Option<Train> {
        let upper = name.trim().to_ascii_uppercase();
        if let Some(k) = upper.strip_prefix("HSLM-A") {
            return Train::hslm_a(k.parse().ok()?);
        }
        let rest = upper.strip_prefix("EN15528-")?;
        let rest = rest.replace(['×', '*'], "X");
        let (category, count) = rest.split_once('X')?;
        Train::en15528(category.trim(), count.trim().parse().ok()?)
    }

    /// Every built-in family, for listings and errors.
    pub fn builtin_names() -> Vec<String> {
        let mut names: Vec<String> = (1..=HSLM_A.len()).map(|k| format!("HSLM-A{k}")).collect();
        names.extend(EN15528.iter().map(|c| format!("EN15528-{} × N", c.0)));
        names
    }

    /// The train in the train-file format (`offset,load`), headed by comment lines naming
    /// it, so that a built-in train can be checked, edited and read back.
    pub fn to_csv(&self) -> String {
        let mut out = format!(
            "# {}: {} axles, {:.4} m from the first to the last, {:.6e} N in all\noffset,load\n",
            self.name,
            self.axles.len(),
            self.length(),
            self.axles.iter().map(|a| a.load).sum::<f64>()
        );
        for a in &self.axles {
            // Shortest round-trip forms: the file reads back to the same numbers.
            out.push_str(&format!("{},{}\n", a.offset, a.load));
        }
        out
    }

    /// Parses a train file: a header `offset,load`, then one axle per line (offset behind
    /// the first axle in m, non-decreasing from 0; load in N, > 0). `file` names it in errors.
    pub fn parse_csv(text: &str, file: &str, name: &str) -> Result<Train, InputError> {
        let mut rows = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let header: Vec<String> = rows
            .headers()
            .map_err(|e| InputError::new(file, "(header)", e, "a header line `offset,load`"))?
            .iter()
            .map(str::to_string)
            .collect();
        if header != ["offset", "load"] {
            return Err(InputError::new(
                file,
                "(header)",
                header.join(","),
                "the header `offset,load` (m behind the first axle, N downward)",
            ));
        }
        let mut axles: Vec<Axle> = Vec::new();
        for (i, rec) in rows.records().enumerate() {
            let line = i + 2;
            let rec = rec.map_err(|e| {
                InputError::new(file, format!("line {line}"), e, "two numbers: offset,load")
            })?;
            let num = |col: usize, what: &str| -> Result<f64, InputError> {
                let s = rec.get(col).unwrap_or("");
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        InputError::new(file, format!("line {line} {what}"), s, "a finite number")
                    })
            };
            let offset = num(0, "offset")?;
            let load = num(1, "load")?;
            let previous = axles.last().map_or(0.0, |a| a.offset);
            if axles.is_empty() && offset != 0.0 {
                return Err(InputError::new(
                    file,
                    format!("line {line} offset"),
                    offset,
                    "0 for the first axle (offsets are measured behind it)",
                ));
            }
            if offset < previous {
                return Err(InputError::new(
                    file,
                    format!("line {line} offset"),
                    offset,
                    format!("an offset ≥ the previous axle's ({previous}): axles front first"),
                ));
            }
            if load <= 0.0 {
                return Err(InputError::new(
                    file,
                    format!("line {line} load"),
                    load,
                    "a positive axle load (N, downward)",
                ));
            }
            if axles.len() == MAX_TRAIN_AXLES {
                return Err(InputError::new(
                    file,
                    format!("line {line}"),
                    "(axle)",
                    format!("at most {MAX_TRAIN_AXLES} axles"),
                ));
            }
            axles.push(Axle { offset, load });
        }
        if axles.is_empty() {
            return Err(InputError::new(
                file,
                "(rows)",
                "(none)",
                "at least one axle",
            ));
        }
        Ok(Train {
            name: Box::leak(name.to_string().into_boxed_str()),
            axles,
        })
    }

    /// Distance from the first to the last axle (m).
    pub fn length(&self) -> f64 {
        self.axles.last().map_or(0.0, |a| a.offset)
    }

    /// The forces the train puts on a structure with rail lines `rails`.
    pub fn loads(&self, rails: usize) -> TrainLoads {
        let lines = rails.clamp(1, 2);
        let mut t = TrainLoads::default();
        for a in &self.axles {
            for line in 0..lines {
                t.offset.push(a.offset);
                t.rail.push(line);
                t.force.push(-a.load / lines as f64);
            }
        }
        t
    }
}

/// A train as the stepper sees it: prescribed contact forces, front first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainLoads {
    /// Distance behind the first axle (m), non-decreasing.
    pub offset: Vec<f64>,
    pub rail: Vec<usize>,
    /// Force on the structure, upward positive (N).
    pub force: Vec<f64>,
    /// The train's modal load as a function of its position, prepared once per sweep for
    /// the exact integrator (shared by every speed of the train); None under Newmark.
    pub position_load: Option<std::sync::Arc<PositionLoad>>,
}

/// A train's loads on the retained modes as a function of the position s of its first
/// axle: p_i(s) = Σ_a F_a φ_i(s − x_a), and beside them the static correction of every
/// load effect, Σ_a F_a R_j(s − x_a). Neither depends on the speed, so one table serves
/// every speed of the train: a scenario reads it at s = v t (`lookup`, through its
/// taps), linearly between nodes s_k = k·ds. Past the last node (every axle has left) the load is zero.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionLoad {
    /// Node spacing (m).
    pub ds: f64,
    /// Nodes; the last is past the structure's end for every axle (a zero row).
    pub nodes: usize,
    /// Values a node: the modes' loads, then the effects' corrections.
    pub width: usize,
    /// Node-major: `data[k · width + j]`.
    pub data: Vec<f64>,
}

impl PositionLoad {
    /// Value j of the row at position `s` ≥ 0, linear between nodes (0 past the table),
    /// given to `put(j, value)` for every j < `width`: each tap of `interpolate_taps`, for
    /// each lane's row in the lockstep engine.
    #[inline(always)]
    pub fn interpolate(&self, s: f64, mut put: impl FnMut(usize, f64)) {
        let u = s / self.ds;
        let k = u.floor();
        if !(k >= 0.0 && k + 1.0 < self.nodes as f64) {
            (0..self.width).for_each(|j| put(j, 0.0));
            return;
        }
        let (w, k) = (u - k, k as usize);
        let a = &self.data[k * self.width..(k + 1) * self.width];
        let b = &self.data[(k + 1) * self.width..(k + 2) * self.width];
        for (j, (&a, &b)) in a.iter().zip(b).enumerate() {
            put(j, a + w * (b - a));
        }
    }

    /// Value j of the row `taps` read at position `s`: Σ_t weight_t · table(s − offset_t),
    /// given to `put(j, value, first)` tap by tap (`first`: the first tap's value, to be
    /// stored; the others' to be added). A train's one tap of weight 1 gives `interpolate`'s
    /// values exactly.
    #[inline(always)]
    pub fn interpolate_taps(&self, taps: &Taps, s: f64, mut put: impl FnMut(usize, f64, bool)) {
        for t in 0..taps.count {
            let weight = taps.weight[t];
            self.interpolate(s - taps.offset[t], |j, v| put(j, weight * v, t == 0));
        }
    }

    /// Bytes of the table.
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f64>()
    }
}

/// How a scenario reads its position table: the sum over its taps of
/// weight · table(s − offset). A train reads its own table once, at its front (`TRAIN`); a
/// moving force (one or two axles, its load an axis of the sweep) reads the unit force's
/// table once an axle, at the axle's offset, scaled by the axle's force (`of_forces`): the
/// table is linear in the loads, so every mass and spacing of the sweep shares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taps {
    pub count: usize,
    /// Distance behind the front (m).
    pub offset: [f64; MAX_CONTACTS],
    pub weight: [f64; MAX_CONTACTS],
}

impl Taps {
    /// A train's own table, once at its front.
    pub const TRAIN: Taps = Taps {
        count: 1,
        offset: [0.0; MAX_CONTACTS],
        weight: [1.0, 0.0, 0.0, 0.0],
    };

    /// The prescribed forces of `car` (`model = "force"`) on the unit force's table
    /// ([`TrainLoads::unit_force`]): one tap a contact, its weight the contact's force.
    pub fn of_forces(car: &Car) -> Taps {
        Taps {
            count: car.contacts,
            offset: car.offset,
            weight: car.prescribed_force,
        }
    }
}

impl TrainLoads {
    /// A force of 1 N upward on the first rail line: the table that every moving force of
    /// a sweep reads through its [`Taps`].
    pub fn unit_force() -> TrainLoads {
        TrainLoads {
            offset: vec![0.0],
            rail: vec![0],
            force: vec![1.0],
            position_load: None,
        }
    }

    /// The prescribed forces of `car` (`model = "force"`) as a train's contacts: what its
    /// start records as the contact forces.
    pub fn of_forces(car: &Car) -> TrainLoads {
        let n = car.contacts;
        TrainLoads {
            offset: car.offset[..n].to_vec(),
            rail: car.rail[..n].to_vec(),
            force: car.prescribed_force[..n].to_vec(),
            position_load: None,
        }
    }

    pub fn contacts(&self) -> usize {
        self.offset.len()
    }

    /// Moves the window `[lo, hi)` of the contacts on a structure of `length` forward to
    /// the front's position `front`: those with offset ≤ front and offset ≥ front − length
    /// (the contacts are front first, so the window's ends only move forward).
    #[inline(always)]
    pub fn advance_window(&self, front: f64, length: f64, (lo, hi): (&mut usize, &mut usize)) {
        while *hi < self.offset.len() && self.offset[*hi] <= front {
            *hi += 1;
        }
        while *lo < *hi && self.offset[*lo] < front - length {
            *lo += 1;
        }
    }

    /// Distance from the first to the last contact (m).
    pub fn length(&self) -> f64 {
        self.offset.last().copied().unwrap_or(0.0)
    }

    /// The mean wheel (contact) load (N, downward positive): the reference of the
    /// contact-force ratio, on either backend.
    pub fn mean_wheel_load(&self) -> f64 {
        -self.force.iter().sum::<f64>() / self.contacts().max(1) as f64
    }

    /// The least wheel load (N): a train's minimum contact force.
    pub fn least_wheel_load(&self) -> f64 {
        self.force.iter().map(|f| -f).fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// HSLM-A`k`'s axles built from Figure E.7's dimensions as the figure draws them, gap by
    /// gap from the front: the power car's 3, 11, 3 m, the 3.525 m coupling, the end coach's
    /// outer bogie d, then D − 1.5 d − 3.525/2 to the first articulation bogie, N times
    /// (d, D − d) through the articulation bogies, its last bogie's d, and the mirror image.
    fn hslm_from_gaps(n: usize, d_coach: f64, d: f64) -> Vec<f64> {
        let into_coach = d_coach - 1.5 * d - 3.525 / 2.0;
        let mut gaps = vec![3.0, 11.0, 3.0, 3.525, d, into_coach];
        for _ in 0..n {
            gaps.extend([d, d_coach - d]);
        }
        gaps.extend([d, into_coach, d, 3.525, 3.0, 11.0, 3.0]);
        let mut x = vec![0.0];
        for g in gaps {
            x.push(x[x.len() - 1] + g);
        }
        x
    }

    #[test]
    fn hslm_a_is_figure_e7_axle_for_axle() {
        for (k, &(n, d_coach, d, p)) in HSLM_A.iter().enumerate() {
            let t = Train::hslm_a(k + 1).unwrap();
            let expected = hslm_from_gaps(n, d_coach, d);
            assert_eq!(t.axles.len(), 2 * n + 14);
            assert_eq!(t.axles.len(), expected.len());
            for (a, e) in t.axles.iter().zip(&expected) {
                assert!(
                    (a.offset - e).abs() < 1e-9,
                    "HSLM-A{}: {} vs {e}",
                    k + 1,
                    a.offset
                );
                assert_eq!(a.load, p * 1e3);
            }
            // First to last: 2·17 + 3.525 + (N + 2)·D; the train is its own mirror image.
            let length = 2.0 * 17.0 + 3.525 + (n + 2) as f64 * d_coach;
            assert!((t.length() - length).abs() < 1e-9);
            for (a, b) in t.axles.iter().zip(t.axles.iter().rev()) {
                assert!((a.offset + b.offset - length).abs() < 1e-9);
            }
        }
        // The lengths the standard's layout gives for the longest and the shortest train.
        assert!((Train::hslm_a(1).unwrap().length() - 397.525).abs() < 1e-9);
        assert!((Train::hslm_a(10).unwrap().length() - 388.525).abs() < 1e-9);
        assert!(Train::hslm_a(0).is_none() && Train::hslm_a(11).is_none());
        assert_eq!(Train::builtin("hslm-a7").unwrap().name, "HSLM-A7");
    }

    #[test]
    fn en15528_wagons_carry_their_category_s_mass_per_metre() {
        // The line categories' mass per metre (t/m), published with their axle loads
        // independently of the wagons' geometry: 4 axles over the wagon's length give it to
        // the rounding of the table's spacings.
        let per_metre = [
            ("A", 5.0),
            ("B1", 5.0),
            ("B2", 6.4),
            ("C2", 6.4),
            ("C3", 7.2),
            ("C4", 8.0),
            ("D2", 6.4),
            ("D3", 7.2),
            ("D4", 8.0),
            ("D5", 8.8),
            ("E4", 8.0),
            ("E5", 8.8),
        ];
        for (cat, p) in per_metre {
            let t = Train::builtin(&format!("EN15528-{cat} × 3")).unwrap();
            assert_eq!(t.axles.len(), 12);
            let tonnes = t.axles[0].load / (1e3 * GRAVITY);
            // Wagon length: first axle of the second wagon less that of the first, which
            // is also overhang + bogies + middle + overhang.
            let wagon = t.axles[4].offset - t.axles[0].offset;
            assert!(
                (4.0 * tonnes / wagon - p).abs() / p < 2e-3,
                "{cat}: {}",
                4.0 * tonnes / wagon
            );
            // Axles 0, 1.8, 1.8 + middle, 3.6 + middle within each wagon.
            let middle = t.axles[2].offset - t.axles[1].offset;
            assert!((t.axles[1].offset - 1.8).abs() < 1e-12);
            assert!((wagon - (3.0 + 3.6 + middle)).abs() < 1e-12);
        }
        assert_eq!(
            Train::builtin("en15528-d4x20").unwrap().name,
            "EN15528-D4 × 20"
        );
        assert_eq!(Train::builtin("EN15528-D4 * 2").unwrap().axles.len(), 8);
        assert!(Train::builtin("EN15528-D4 × 0").is_none());
        assert!(Train::builtin("EN15528-D9 × 2").is_none());
        assert!(Train::builtin(&format!("EN15528-D4 × {}", MAX_TRAIN_AXLES / 4 + 1)).is_none());
    }

    #[test]
    fn a_built_in_train_exports_to_a_file_that_reads_back_the_same() {
        for name in ["HSLM-A4", "EN15528-E5 × 7"] {
            let t = Train::builtin(name).unwrap();
            let back = Train::parse_csv(&t.to_csv(), "t.csv", name).unwrap();
            assert_eq!(back.axles, t.axles);
        }
    }

    #[test]
    fn a_train_file_is_checked_line_by_line() {
        let t = Train::parse_csv("offset,load\n0,1e5\n2.5,1e5\n", "t.csv", "t.csv").unwrap();
        assert_eq!(t.axles.len(), 2);
        let e = Train::parse_csv("offset,load\n0,1e5\n-1,1e5\n", "t.csv", "t").unwrap_err();
        assert_eq!(e.key, "line 3 offset");
        let e = Train::parse_csv("x,y\n0,1\n", "t.csv", "t").unwrap_err();
        assert_eq!(e.key, "(header)");
        let e = Train::parse_csv("offset,load\n0,0\n", "t.csv", "t").unwrap_err();
        assert_eq!(e.key, "line 2 load");
    }
}
