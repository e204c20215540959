//! The wheels on the rail: unsprung mass, static load and Hertz constant, read from TOML or defaulted.
//!
//! A wheels file has one `[[wheel]]` table per wheel, in the order of the
//! table's loads:
//!
//! ```toml
//! [[wheel]]
//! unsprung_mass_kg = 600.0
//! static_load_n = 75000.0
//! hertz_n_per_m1_5 = 9.4e10      # or the two radii below
//!
//! [[wheel]]
//! unsprung_mass_kg = 600.0
//! static_load_n = 75000.0
//! wheel_radius_m = 0.46
//! rail_head_radius_m = 0.3
//! ```
//!
//! **Hertz constant from the radii** ([`hertz_from_radii_n_per_m1_5`]): the
//! wheel tread is taken as a cylinder of the rolling radius `R_w` (no
//! transverse curvature) and the rail head as a cylinder of the crown
//! radius `R_r` across the rail (straight along it), both steel (E = 210 GPa,
//! ν = 0.3). Hertz's elliptical contact with principal radii `R_w`, `R_r`
//! gives, with the equivalent radius `R_e = √(R_w·R_r)`, the contact modulus
//! `E* = E / (2(1 − ν²))` and Johnson's (Contact Mechanics, 1985, §4.2)
//! approximation of the approach factor
//! `F2 = 1 − ((R_max/R_min)^0.0684 − 1)^1.531`,
//!
//! ```text
//! P = C·δ^{3/2},   C = (4/3)·E*·√R_e · F2^{−3/2}    (N/m^1.5)
//! ```
//!
//! (`F2^{−3/2}` is 1.007 for 0.46/0.3 m and 1.03 for a radius ratio of 3).
//!
//! **The default wheel** ([`default_wheel`]): a passenger coach's wheel,
//! half of a wheelset with axle boxes (unsprung mass 600 kg), a 15 t axle
//! load (static load 75 kN per wheel) and new profiles (rolling radius
//! 0.46 m, rail crown radius 0.3 m as on a UIC 60 rail): C = 9.43·10^10 N/m^1.5.

use super::short;
use super::track::{ConfigError, toml_error};
use railgreen_core::Wheel;
use serde::Deserialize;

/// Young's modulus of wheel and rail steel, Pa.
pub const STEEL_YOUNG_PA: f64 = 210e9;
/// Poisson's ratio of wheel and rail steel.
pub const STEEL_POISSON: f64 = 0.3;
/// Rolling radius of the default wheel, m.
pub const DEFAULT_WHEEL_RADIUS_M: f64 = 0.46;
/// Rail head (crown) radius of the default contact, m.
pub const DEFAULT_RAIL_HEAD_RADIUS_M: f64 = 0.3;
/// Unsprung mass of the default wheel (half a passenger wheelset), kg.
pub const DEFAULT_UNSPRUNG_MASS_KG: f64 = 600.0;
/// Static load of the default wheel (15 t axle load), N.
pub const DEFAULT_STATIC_LOAD_N: f64 = 75e3;

/// Radii accepted, m (a wheel is ~0.5 m, a flat rail head ~1 m).
pub const RADIUS_RANGE_M: (f64, f64) = (1e-3, 100.0);
/// Unsprung masses accepted, kg.
pub const MASS_RANGE_KG: (f64, f64) = (0.1, 1e6);
/// Static loads accepted, N.
pub const LOAD_RANGE_N: (f64, f64) = (1.0, 1e8);
/// Hertz constants accepted, N/m^1.5 (a steel wheel on a rail: ~1e11).
pub const HERTZ_RANGE: (f64, f64) = (1e6, 1e14);

/// Hertz constant C (N/m^1.5) of a steel wheel of rolling radius
/// `wheel_radius_m` on a steel rail head of crown radius
/// `rail_head_radius_m` (module docs: formula and assumptions).
///
/// ```
/// use railgreen_precompute::model::wheel::hertz_from_radii_n_per_m1_5;
/// let c = hertz_from_radii_n_per_m1_5(0.46, 0.3);
/// assert!((c / 9.43e10 - 1.0).abs() < 2e-3);
/// ```
pub fn hertz_from_radii_n_per_m1_5(wheel_radius_m: f64, rail_head_radius_m: f64) -> f64 {
    let e_star = STEEL_YOUNG_PA / (2.0 * (1.0 - STEEL_POISSON * STEEL_POISSON));
    let r_e = (wheel_radius_m * rail_head_radius_m).sqrt();
    let ratio = wheel_radius_m.max(rail_head_radius_m) / wheel_radius_m.min(rail_head_radius_m);
    let f2 = 1.0 - (ratio.powf(0.0684) - 1.0).powf(1.531);
    4.0 / 3.0 * e_star * r_e.sqrt() * f2.powf(-1.5)
}

/// The documented default wheel (module docs).
///
/// ```
/// let w = railgreen_precompute::model::wheel::default_wheel();
/// assert_eq!((w.unsprung_mass_kg, w.static_load_n), (600.0, 75e3));
/// ```
pub fn default_wheel() -> Wheel {
    Wheel {
        unsprung_mass_kg: DEFAULT_UNSPRUNG_MASS_KG as f32,
        static_load_n: DEFAULT_STATIC_LOAD_N as f32,
        hertz_n_per_m1_5: hertz_from_radii_n_per_m1_5(
            DEFAULT_WHEEL_RADIUS_M,
            DEFAULT_RAIL_HEAD_RADIUS_M,
        ) as f32,
    }
}

/// One `[[wheel]]` table of a wheels file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct WheelEntry {
    unsprung_mass_kg: f64,
    static_load_n: f64,
    hertz_n_per_m1_5: Option<f64>,
    wheel_radius_m: Option<f64>,
    rail_head_radius_m: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WheelsFile {
    #[serde(default)]
    wheel: Vec<WheelEntry>,
}

impl WheelEntry {
    fn to_wheel(&self, k: usize) -> Result<Wheel, ConfigError> {
        let bad = |field: &str, message: String| ConfigError {
            field: format!("wheel[{k}].{field}"),
            message,
        };
        let within = |field: &str, v: f64, (lo, hi): (f64, f64), unit: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(v)
            } else {
                Err(bad(
                    field,
                    format!(
                        "must be finite and within [{}, {}] {unit}, got {}",
                        short(lo),
                        short(hi),
                        short(v)
                    ),
                ))
            }
        };
        // f32 holds the kernel's values: keep them well inside its range.
        let mass = within(
            "unsprung_mass_kg",
            self.unsprung_mass_kg,
            MASS_RANGE_KG,
            "kg",
        )?;
        let load = within("static_load_n", self.static_load_n, LOAD_RANGE_N, "N")?;
        let hertz = match (
            self.hertz_n_per_m1_5,
            self.wheel_radius_m,
            self.rail_head_radius_m,
        ) {
            (Some(c), None, None) => within("hertz_n_per_m1_5", c, HERTZ_RANGE, "N/m^1.5")?,
            (None, Some(rw), Some(rr)) => {
                let rw = within("wheel_radius_m", rw, RADIUS_RANGE_M, "m")?;
                let rr = within("rail_head_radius_m", rr, RADIUS_RANGE_M, "m")?;
                let c = hertz_from_radii_n_per_m1_5(rw, rr);
                if !(c.is_finite() && (HERTZ_RANGE.0..=HERTZ_RANGE.1).contains(&c)) {
                    return Err(ConfigError {
                        field: format!("wheel[{k}]"),
                        message: format!(
                            "`wheel_radius_m` = {} m and `rail_head_radius_m` = {} m give a \
                             Hertz constant of {} N/m^1.5, outside [{}, {}]: give radii of a \
                             wheel on a rail (their ratio at most about 10)",
                            short(rw),
                            short(rr),
                            short(c),
                            short(HERTZ_RANGE.0),
                            short(HERTZ_RANGE.1)
                        ),
                    });
                }
                c
            }
            _ => {
                return Err(ConfigError {
                    field: format!("wheel[{k}]"),
                    message: "give either `hertz_n_per_m1_5` or both `wheel_radius_m` and \
                              `rail_head_radius_m`"
                        .into(),
                });
            }
        };
        Ok(Wheel {
            unsprung_mass_kg: mass as f32,
            static_load_n: load as f32,
            hertz_n_per_m1_5: hertz as f32,
        })
    }
}

/// The wheels of a wheels file's text, checked against the table's `n_loads`.
///
/// ```
/// use railgreen_precompute::model::wheel::wheels_from_toml_str;
/// let text = "[[wheel]]\nunsprung_mass_kg = 600.0\nstatic_load_n = 7.5e4\nhertz_n_per_m1_5 = 9e10\n";
/// assert_eq!(wheels_from_toml_str(text, 1)?[0].static_load_n, 7.5e4);
/// assert!(wheels_from_toml_str(text, 2).is_err()); // one wheel for two loads
/// # Ok::<(), railgreen_precompute::ConfigError>(())
/// ```
pub fn wheels_from_toml_str(text: &str, n_loads: usize) -> Result<Vec<Wheel>, ConfigError> {
    let file: WheelsFile = toml::from_str(text).map_err(|e| ConfigError {
        field: String::new(),
        message: format!("malformed wheels file: {}", toml_error(text, &e)),
    })?;
    if file.wheel.len() != n_loads {
        return Err(ConfigError {
            field: "wheel".into(),
            message: format!(
                "{} [[wheel]] table(s) for a table of {n_loads} load(s): give one per load, in \
                 the order of the table's load positions",
                file.wheel.len()
            ),
        });
    }
    file.wheel
        .iter()
        .enumerate()
        .map(|(k, w)| w.to_wheel(k))
        .collect()
}

/// `default` (the default wheel under every load) or a wheels file's path,
/// for a table of `n_loads` loads.
pub fn load_wheels(spec: &str, n_loads: usize) -> Result<Vec<Wheel>, ConfigError> {
    if spec == "default" {
        return Ok(vec![default_wheel(); n_loads]);
    }
    let path = std::path::Path::new(spec);
    if path.is_file() {
        super::input::check_size(path).map_err(|message| ConfigError {
            field: String::new(),
            message: format!("wheels {message}"),
        })?;
    }
    let text = std::fs::read_to_string(spec).map_err(|e| ConfigError {
        field: String::new(),
        message: format!("wheels `{spec}` is neither `default` nor a readable file: {e}"),
    })?;
    wheels_from_toml_str(&text, n_loads).map_err(|mut e| {
        e.message = format!("{} (in {spec})", e.message);
        e
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_constant_is_the_sphere_on_flat_one_for_equal_radii() {
        // Equal radii: a circular contact, F2 = 1, C = 4/3·E*·√R.
        let r: f64 = 0.4;
        let e_star = 210e9 / (2.0 * 0.91);
        let c = hertz_from_radii_n_per_m1_5(r, r);
        assert!((c / (4.0 / 3.0 * e_star * r.sqrt()) - 1.0).abs() < 1e-12);
        // Symmetric in the radii, and the ellipticity factor stiffens a little.
        let (a, b) = (
            hertz_from_radii_n_per_m1_5(0.46, 0.3),
            hertz_from_radii_n_per_m1_5(0.3, 0.46),
        );
        assert_eq!(a, b);
        let round = 4.0 / 3.0 * e_star * (0.46f64 * 0.3).sqrt().sqrt();
        assert!(a > round && a < 1.01 * round, "{a:e} vs {round:e}");
    }

    #[test]
    fn bad_wheels_files_name_the_field() {
        let one = |body: &str| format!("[[wheel]]\n{body}\n");
        let cases = [
            (
                one("unsprung_mass_kg = -1.0\nstatic_load_n = 1e4\nhertz_n_per_m1_5 = 9e10"),
                "wheel[0].unsprung_mass_kg",
            ),
            (
                one("unsprung_mass_kg = 600.0\nstatic_load_n = nan\nhertz_n_per_m1_5 = 9e10"),
                "wheel[0].static_load_n",
            ),
            (
                one("unsprung_mass_kg = 600.0\nstatic_load_n = 1e4"),
                "either `hertz_n_per_m1_5`",
            ),
            (
                one(
                    "unsprung_mass_kg = 600.0\nstatic_load_n = 1e4\nhertz_n_per_m1_5 = 9e10\nwheel_radius_m = 0.4",
                ),
                "either",
            ),
            (
                one(
                    "unsprung_mass_kg = 600.0\nstatic_load_n = 1e4\nwheel_radius_m = 0.4\nrail_head_radius_m = 0",
                ),
                "rail_head_radius_m",
            ),
            (
                one("unsprung_mass_kg = 600.0\nstatic_load_n = 1e4\nhertz = 1"),
                "unknown field `hertz`",
            ),
        ];
        for (text, want) in cases {
            let e = wheels_from_toml_str(&text, 1).unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
        let e = load_wheels("/nonexistent/wheels.toml", 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("neither `default` nor a readable file"), "{e}");
        assert_eq!(load_wheels("default", 3).unwrap().len(), 3);
    }
}
