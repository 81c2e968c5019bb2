//! The columns of `scenarios.csv`: one schema, used to validate plots before a run and
//! to write, merge and read tables after it.

/// The input columns of `scenarios.csv`, what makes a scenario (every sweep axis sets one):
/// the first eight follow `id`, the others stand later in the table. The reducers and the
/// history datasets repeat them beside their values.
pub const INPUT_COLUMNS: [&str; 13] = [
    "speed",
    "speed_ratio",
    "car_mass",
    "mass_ratio",
    "axle_spacing",
    "span_ratio",
    "contact_stiffness",
    "damping_ratio",
    "lateral_offset",
    "train",
    "irregularity_seed",
    "damage_factor",
    "modulus_factor",
];

/// What sets the columns of a sweep's `scenarios.csv`: the spans and monitor points, and the
/// optional columns appended last (so that every other column keeps its position).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Columns {
    pub spans: usize,
    pub monitors: usize,
    /// Speeds given in km/h (`motion.speed_kmh` or a `speed_kmh` axis): a `speed_kmh` column.
    pub speed_kmh: bool,
    /// The structure's free vibration after the last axle leaves is followed until no later
    /// peak is possible (`motion.free_vibration = "auto"`): its length and whether it closed.
    pub free_vibration: bool,
    /// A sweep over bridges (`sweep.bridge`): the bridge's name.
    pub bridges: bool,
}

impl Columns {
    /// Column names, in order.
    pub fn header(&self) -> Vec<String> {
        let mut h = csv_header(self.spans, self.monitors);
        if self.speed_kmh {
            h.push("speed_kmh".to_string());
        }
        if self.free_vibration {
            h.push("free_vibration".to_string());
            h.push("window_closed".to_string());
        }
        if self.bridges {
            h.push("bridge".to_string());
        }
        h
    }
}

/// Column names of `scenarios.csv` for a sweep with `spans` spans and `monitors` monitor
/// points, without the optional columns ([`Columns::header`] has them).
pub fn csv_header(spans: usize, monitors: usize) -> Vec<String> {
    let mut h: Vec<String> = std::iter::once("id")
        .chain(INPUT_COLUMNS[..8].iter().copied())
        .map(|s| s.to_string())
        .collect();
    for j in 1..=spans {
        h.push(format!("max_down_{j}"));
        h.push(format!("static_down_{j}"));
        h.push(format!("daf_{j}"));
    }
    for s in [
        "min_contact_force",
        "min_contact_ratio",
        "loss_of_contact",
        "loss_time",
        "max_car_accel",
        "mean_iterations",
        "max_iterations",
        "unconverged_steps",
        "status",
    ] {
        h.push(s.to_string());
    }
    for m in 1..=monitors {
        h.push(format!("max_down_m{m}"));
    }
    // Appended after the original columns, so that those keep their positions.
    for s in [
        "loss_contact",
        "loss_position",
        "airborne_time",
        "max_car_disp_change",
        "lateral_offset",
    ] {
        h.push(s.to_string());
    }
    for j in 1..=spans {
        h.push(format!("max_deck_accel_{j}"));
    }
    for m in 1..=monitors {
        h.push(format!("max_deck_accel_m{m}"));
    }
    h.push("train".to_string());
    // Beam models: the mid-span bending moments (empty cells for the plate, imported modes).
    for j in 1..=spans {
        h.push(format!("max_moment_{j}"));
        h.push(format!("static_moment_{j}"));
        h.push(format!("daf_moment_{j}"));
        h.push(format!("moment_truncation_{j}"));
    }
    // The random track profile's seed (empty on a deterministic or smooth track).
    h.push("irregularity_seed".to_string());
    // The structure's state (empty when the sweep gives neither).
    h.push("damage_factor".to_string());
    h.push("modulus_factor".to_string());
    h
}
