//! What a column is called on a figure: its name, symbol and unit, and the factor from the
//! table's SI value to the unit shown (deflections in mm).

/// How one column is shown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    /// Words: "speed ratio".
    pub name: &'static str,
    /// Symbol: "v / v_cr".
    pub symbol: &'static str,
    /// Unit shown ("" for a ratio).
    pub unit: &'static str,
    /// Shown value = table value × scale.
    pub scale: f64,
}

const fn q(name: &'static str, symbol: &'static str, unit: &'static str, scale: f64) -> Quantity {
    Quantity {
        name,
        symbol,
        unit,
        scale,
    }
}

/// The column without its index: `daf_3` → `daf`, `max_down_m2` → `max_down_m`.
fn family(column: &str) -> &str {
    let t = column.trim_end_matches(|c: char| c.is_ascii_digit());
    if t.len() < column.len() {
        t.trim_end_matches('_')
    } else {
        column
    }
}

/// How `column` (of `scenarios.csv` or of a history) is shown.
pub fn quantity(column: &str) -> Quantity {
    match family(column) {
        "speed" => q("speed", "v", "m/s", 1.0),
        "speed_ratio" => q("speed ratio", "v / v_cr", "", 1.0),
        "car_mass" => q("car mass", "m_car", "kg", 1.0),
        "mass_ratio" => q("mass ratio", "m_car / m_structure", "", 1.0),
        "axle_spacing" => q("axle spacing", "s", "m", 1.0),
        "span_ratio" => q("span ratio", "s / l₁", "", 1.0),
        "contact_stiffness" => q("contact stiffness", "k", "N/m", 1.0),
        "damping_ratio" => q("damping ratio", "ζ", "", 1.0),
        "lateral_offset" => q("lateral offset of the car's CG", "e_y", "mm", 1e3),
        "max_down" | "max_down_m" => q("largest downward deflection", "w_max", "mm", 1e3),
        "static_down" => q("static downward deflection", "w_static", "mm", 1e3),
        "max_deck_accel" | "max_deck_accel_m" => {
            q("largest deck acceleration", "|a|_max", "m/s²", 1.0)
        }
        "max_deck_accel_max" => q(
            "largest deck acceleration of the spans",
            "|a|_max",
            "m/s²",
            1.0,
        ),
        "daf" => q("dynamic amplification factor", "DAF", "", 1.0),
        "daf_max" => q("largest DAF of the spans", "DAF_max", "", 1.0),
        "max_down_max" => q(
            "largest downward deflection of the spans",
            "w_max",
            "mm",
            1e3,
        ),
        "min_contact_force" => q("smallest wheel force", "F_min", "N", 1.0),
        "min_contact_ratio" => q(
            "smallest wheel force ÷ static wheel load",
            "F_min / F_static",
            "",
            1.0,
        ),
        "loss_of_contact" => q("loss of contact", "", "", 1.0),
        "loss_time" => q("time of the first loss of contact", "t_loss", "s", 1.0),
        "loss_position" => q("position of the first loss of contact", "x_loss", "m", 1.0),
        "max_car_accel" => q("largest car acceleration", "|a|_max", "m/s²", 1.0),
        "max_car_disp_change" => q("largest car displacement change", "|Δz|_max", "mm", 1e3),
        "airborne_time" => q("time with a wheel off its rail", "t_air", "s", 1.0),
        "mean_iterations" => q("coupling iterations per step", "", "", 1.0),
        "p_loss" => q("probability of loss of contact", "P_loss", "", 1.0),
        // History columns (displacements upward positive).
        "time" => q("time", "t", "s", 1.0),
        "x" => q("contact position", "x", "m", 1.0),
        "rail_w" => q("rail deflection under the contact (upward)", "w", "mm", 1e3),
        "contact_force" => q("wheel force (compression)", "F", "N", 1.0),
        "car_heave" => q("car body heave (upward)", "z", "mm", 1e3),
        "car_pitch" => q("car body pitch (nose up)", "θ", "mrad", 1e3),
        "car_heave_accel" => q("car body heave acceleration", "z̈", "m/s²", 1.0),
        "car_pitch_accel" => q("car body pitch acceleration", "θ̈", "rad/s²", 1.0),
        "w_mid" => q("mid-span deflection (upward)", "w", "mm", 1e3),
        "w_m" => q("deflection at the monitor point (upward)", "w", "mm", 1e3),
        "iterations" => q("coupling iterations", "", "", 1.0),
        "structure_energy" => q("structure energy", "E", "J", 1.0),
        _ => q("", "", "", 1.0),
    }
}

impl Quantity {
    /// An axis title: "speed ratio v / v_cr", "largest downward deflection w_max (mm)".
    pub fn axis(&self, column: &str) -> String {
        let name = if self.name.is_empty() {
            column
        } else {
            self.name
        };
        let mut s = name.to_string();
        if !self.symbol.is_empty() {
            s += " ";
            s += self.symbol;
        }
        if !self.unit.is_empty() {
            s += &format!(" ({})", self.unit);
        }
        s
    }

    /// A short name for titles: the symbol when it reads well, else the name.
    pub fn short(&self, column: &str) -> String {
        let base = match (self.symbol, self.name) {
            ("DAF", _) => "DAF".to_string(),
            (_, "") => column.to_string(),
            (_, n) => n.to_string(),
        };
        // A per-span or per-monitor column says which: "DAF of span 1".
        let digits = column.len() - column.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        if digits == 0 || self.name.is_empty() {
            return base;
        }
        let j = &column[column.len() - digits..];
        match family(column) {
            "contact_force" | "rail_w" => format!("{base} at contact {j}"),
            f if f.ends_with("_m") => format!("{base} at monitor {j}"),
            "daf" | "max_down" | "static_down" | "max_deck_accel" | "w_mid" => {
                format!("{base} of span {j}")
            }
            _ => format!("{base} {j}"),
        }
    }

    /// A legend or panel label for one value: "v = 1.05 m/s", "mass ratio 0.4".
    pub fn value(&self, column: &str, v: f64) -> String {
        let shown = crate::config::axes::decimal(v * self.scale);
        let number = if self.unit == "N/m"
            && shown > 0.0
            && (shown.log10() - shown.log10().round()).abs() < 1e-9
        {
            power_of_ten(shown.log10().round() as i32)
        } else {
            format!("{shown}")
        };
        match (self.symbol.is_empty(), self.unit.is_empty()) {
            (false, false) => format!("{} = {number} {}", self.symbol, self.unit),
            (false, true) if self.symbol.len() <= 3 => format!("{} = {number}", self.symbol),
            _ => format!(
                "{} {number}",
                if self.name.is_empty() {
                    column
                } else {
                    self.name
                }
            ),
        }
    }
}

/// 10 with a superscript exponent: 10⁵, 10⁻³.
pub fn power_of_ten(k: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if k < 0 {
        s.push('⁻');
    }
    for d in k.unsigned_abs().to_string().chars() {
        s.push(SUP[d.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_symbols_and_units() {
        assert_eq!(
            quantity("daf_3").axis("daf_3"),
            "dynamic amplification factor DAF"
        );
        assert_eq!(
            quantity("max_down_1").axis("max_down_1"),
            "largest downward deflection w_max (mm)"
        );
        assert_eq!(quantity("speed").value("speed", 1.05), "v = 1.05 m/s");
        assert_eq!(
            quantity("contact_stiffness").value("contact_stiffness", 1e5),
            "k = 10⁵ N/m"
        );
        assert_eq!(
            quantity("mass_ratio").value("mass_ratio", 0.4),
            "mass ratio 0.4"
        );
        assert_eq!(quantity("w_mid_2").scale, 1e3);
        assert_eq!(power_of_ten(-12), "10⁻¹²");
    }

    #[test]
    fn titles_use_words_and_name_the_span() {
        let short = |c: &str| quantity(c).short(c);
        assert_eq!(short("daf_1"), "DAF of span 1");
        assert_eq!(short("daf"), "DAF");
        assert_eq!(short("daf_max"), "largest DAF of the spans");
        assert_eq!(short("p_loss"), "probability of loss of contact");
        assert_eq!(
            short("max_down_m2"),
            "largest downward deflection at monitor 2"
        );
        assert_eq!(
            short("contact_force_3"),
            "wheel force (compression) at contact 3"
        );
        assert_eq!(short("speed_ratio"), "speed ratio");
    }
}
